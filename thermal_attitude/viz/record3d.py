"""Columns of the 3-axis spacecraft sent to Rerun with ``send_columns``: the time series and the 3-D frames.

A run's output columns (simulate's dict, a CSV/Parquet table, or the live
rows) become a :class:`Batch3D`: the logged columns, the derived ones
(:class:`Derived`: pointing error, momentum drift, deflection along each
bending direction, the sun's flux ν S0) and the drawing frames, which carry the
attitude, its exaggerated ghost, the deflection of every appendage at its
stations (in B), the sun vector (in N; None while unknown), whether the sun
is up and the frame's text.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import blueprint3d as B3
from .record import EclipseDetector, send_eclipse_events, time_column, to_ns
from .spacecraft3d import ARCSEC, Scene3D, exaggerated_attitude, rotation_vector, shape_of

QUAT = ("qw", "qx", "qy", "qz")


@dataclass
class Frames3D:
    """Drawing frames: times (ns), quaternions q and ghost (K, 4; scalar first, B in N), {name: w (K, n, 3)},
    sun (K, 3) in N or None, lit (K,) or None (unknown: drawn), and the frame's text (K,)."""

    t_ns: np.ndarray
    quaternion: np.ndarray
    ghost: np.ndarray
    deflection: dict
    sun: np.ndarray | None
    lit: np.ndarray | None
    text: list


@dataclass
class Batch3D:
    """Columns ready to send: {column: (t_ns, values)} and the drawing frames."""

    series: dict
    frames: Frames3D | None = None

    @property
    def rows(self) -> int:
        """The longest series' length."""
        return max((len(t) for t, _ in self.series.values()), default=0)


class Derived:
    """The derived columns of successive batches: φ relative to the scene's ``q_ref`` (or else the first attitude
    seen), the momentum drift relative to the first H seen (q0, H0)."""

    def __init__(self, scene: Scene3D):
        self.scene = scene
        self.q0: np.ndarray | None = None if scene.q_ref is None else np.array(scene.q_ref, dtype=float)
        self.H0: np.ndarray | None = None

    def __call__(self, cols: dict) -> dict[str, np.ndarray]:
        """``phi_x..z`` (arcsec), ``H_drift`` (N m s), ``<name>.w<suffix>`` (m) of the columns present."""
        out = {}
        if set(QUAT) <= cols.keys():
            q = np.column_stack([np.asarray(cols[c], dtype=float) for c in QUAT])
            if self.q0 is None and len(q):
                self.q0 = q[0] / np.linalg.norm(q[0])
            if self.q0 is not None:
                phi = rotation_vector(self.q0, q) * ARCSEC
                out.update({f"phi_{a}": phi[:, j] for j, a in enumerate("xyz")})
        if {"Hx", "Hy", "Hz"} <= cols.keys():
            H = np.column_stack([np.asarray(cols[c], dtype=float) for c in ("Hx", "Hy", "Hz")])
            if self.H0 is None and len(H):
                self.H0 = H[0]
            if self.H0 is not None:
                out["H_drift"] = np.linalg.norm(H - self.H0, axis=1)
        for a in self.scene.appendages:
            tip = [f"{a.name}.tip_{c}" for c in "xyz"]
            if set(tip) <= cols.keys():
                w = np.column_stack([np.asarray(cols[c], dtype=float) for c in tip]) @ a.directions.T
                out.update({f"{a.name}.w{s}": w[:, j] for j, s in enumerate(a.suffixes)})
        return out


def _dT(a, cols: dict, idx) -> np.ndarray:
    """ΔT (K, n_dir) of appendage a at samples idx (0 where the log lacks it)."""
    names = [f"{a.name}.dT"] if len(a.suffixes) == 1 else [f"{a.name}.dT{s}" for s in a.suffixes]
    return np.column_stack([np.asarray(cols[c], dtype=float)[idx] if c in cols else np.zeros(len(idx))
                            for c in names])


def deflections(scene: Scene3D, cols: dict, idx) -> dict[str, np.ndarray]:
    """{name: w (K, n, 3)} at samples idx: the model's shape through the logged stations (or the tip alone).

    Stations are the batch run's ``<name>.v_0.25L<suffix>`` … ``v_L`` columns
    (:mod:`thermal_attitude.model.spacecraft.stations`); a log without them (MCAP telemetry) gives the tip.
    """
    from ..model.spacecraft.stations import STATION_FRACTIONS, station_name

    out = {}
    for a in scene.appendages:
        stems = [f"{a.name}.{station_name(f)}" for f in STATION_FRACTIONS]
        if all(f"{stem}{s}" in cols for stem in stems for s in a.suffixes):
            bend = np.stack([np.column_stack([np.asarray(cols[f"{stem}{s}"], dtype=float)[idx] for stem in stems])
                             for s in a.suffixes], axis=1)
            out[a.name] = shape_of(a, a.stations(), bend, _dT(a, cols, idx), np.array(STATION_FRACTIONS) * a.L)
        elif all(f"{a.name}.tip_{c}" in cols for c in "xyz"):
            tip = np.column_stack([np.asarray(cols[f"{a.name}.tip_{c}"], dtype=float)[idx] for c in "xyz"])
            out[a.name] = shape_of(a, a.stations(), (tip @ a.directions.T)[:, :, None], _dT(a, cols, idx))
    return out


def frame_text(t_ns, phi, bending: dict, sun=None, reference: str = "q(0)") -> list[str]:
    """The frame's text: t, the pointing error φ (from ``reference``) and its size, the sun's flux ν S0 (``sun``,
    per frame, when known; "eclipse" at 0) and each tip's deflection along its bending directions."""
    lines = []
    for k, t in enumerate(np.asarray(t_ns).tolist()):
        p = phi[k]
        text = [f"t = {t * 1e-9:.2f} s", f"|φ| = {np.linalg.norm(p):.2f} arcsec (from {reference})",
                f"φ = ({p[0]:+.1f}, {p[1]:+.1f}, {p[2]:+.1f}) arcsec"]
        if sun is not None and math.isfinite(sun[k]):
            text.append(f"sun: ν S0 = {sun[k]:.0f} W/m²" + (" (eclipse)" if sun[k] <= 0.0 else ""))
        text += [f"{name} tip: {v[k]:+.4f} m" for name, v in bending.items()]
        lines.append("\n\n".join(text))
    return lines


def _frames(scene: Scene3D, cols: dict, t_ns, idx, q0, sun, lit, shapes=None) -> Frames3D:
    """Frames at samples idx of the columns ``cols`` (with the derived ones)."""
    quat = np.column_stack([np.asarray(cols[c], dtype=float)[idx] for c in QUAT])
    phi = np.column_stack([cols[f"phi_{a}"][idx] for a in "xyz"])
    ghost = exaggerated_attitude(q0, phi / ARCSEC, scene.attitude_scale)
    bending = {f"{a.name}{s}": cols[f"{a.name}.w{s}"][idx] for a in scene.appendages for s in a.suffixes
               if f"{a.name}.w{s}" in cols}
    deflection = deflections(scene, cols, idx) if shapes is None else shapes
    flux = np.asarray(cols["S0_nu"], dtype=float)[idx] if "S0_nu" in cols else None
    return Frames3D(t_ns[idx], quat, ghost, deflection, sun, lit,
                    frame_text(t_ns[idx], phi, bending, flux, scene.reference))


def columns_batch(out: dict, scene: Scene3D, *, shape_period: float, sun_N=None, nu=None, S0=None) -> Batch3D:
    """A :class:`Batch3D` from the output columns of a 3-axis run (simulate's dict or a table).

    Frames every ``shape_period`` s of sim time; each appendage's shape is the
    model's through its logged stations (:func:`deflections`).  ``sun_N`` is
    the unit sun vector in N, (3,) or per sample (K, 3), if known; ``nu``
    the illumination per sample (hides the sun arrow in eclipse, marks entry
    and exit) and ``S0`` the solar constant (plots ν S0 beside the flux).
    """
    t = np.asarray(out["t"], dtype=float)
    t_ns = to_ns(t)
    cols = dict(out)
    state = Derived(scene)
    cols.update(state(cols))
    if nu is not None:
        cols["S0_nu"] = np.asarray(nu, dtype=float) * (1.0 if S0 is None else S0)
    series = {s.column: (t_ns, np.asarray(cols[s.column], dtype=float)) for s in B3.series_for(scene, cols)}
    if not set(QUAT) <= cols.keys():
        return Batch3D(series)
    step = max(1, int(round(shape_period / (t[1] - t[0])))) if t.size > 1 else 1
    idx = np.arange(0, t.size, step)
    sun = None if sun_N is None else np.broadcast_to(np.asarray(sun_N, dtype=float), (t.size, 3))[idx]
    lit = None if nu is None else np.asarray(nu, dtype=float)[idx] > 0.0
    return Batch3D(series, _frames(scene, cols, t_ns, idx, state.q0, sun, lit))


def rows_batch(rows: list, values: np.ndarray, columns: tuple[str, ...], scene: Scene3D,
               state: Derived) -> Batch3D:
    """A :class:`Batch3D` from the live mirror's queued rows (t, _, {name: w (n, 3)} or None, sun or None).

    ``values`` (len(rows), len(columns)) holds the rows' outputs as floats; ``state`` the first attitude and
    momentum seen (kept across batches).  A column ``S`` (the flux in use, ν S0: the live plant's outputs carry it)
    gives the sun's flux ``S0_nu`` beside the appendages' flux, hides the sunlight arrow while it is 0 and marks
    eclipse entry and exit, as ``nu`` does for a batch run; a row without it (NaN) leaves ν unknown.
    """
    t_ns = to_ns([r[0] for r in rows])
    cols = {c: values[:, i] for i, c in enumerate(columns)}
    derived = state(cols)
    cols.update(derived)
    S = cols.pop("S", None)
    known = S is not None and bool(np.isfinite(S).all())
    if known:
        cols["S0_nu"] = S
    series = {s.column: (t_ns, cols[s.column]) for s in B3.series_for(scene, cols)}
    shaped = [i for i, r in enumerate(rows) if isinstance(r[2], dict) and set(r[2]) == set(scene.names)]
    if not shaped or state.q0 is None:
        return Batch3D(series)
    deflection = {n: np.array([rows[i][2][n] for i in shaped]) for n in scene.names}
    suns = [rows[i][3] for i in shaped]
    sun = np.array(suns, dtype=float) if all(s is not None for s in suns) else None
    idx = np.array(shaped)
    lit = S[idx] > 0.0 if known else None
    return Batch3D(series, _frames(scene, cols, t_ns, idx, state.q0, sun, lit, deflection))


def send_batch3d(rec, batch: Batch3D, scene: Scene3D, series, plots, eclipses: EclipseDetector) -> int:
    """Send one batch with ``send_columns``; returns rows sent."""
    import rerun as rr

    by_column = {s.column: s for s in series}
    for column, (t_ns, values) in batch.series.items():
        rec.send_columns(by_column[column].entity, indexes=time_column(t_ns),
                         columns=rr.Scalars.columns(scalars=values))
    if "S0_nu" in batch.series:
        _send_events3d(rec, batch.series, plots, eclipses)
    if batch.frames is not None:
        _send_frames3d(rec, batch.frames, scene)
    return batch.rows


def _send_events3d(rec, series: dict, plots, eclipses: EclipseDetector) -> None:
    """Eclipse markers on every plot (at its first series' value) and one text line per event."""
    import rerun as rr

    t_S, S = series["S0_nu"]

    def mark(which, idx, t_ev):
        for p in plots:
            column = next((c for c in p.columns if c in series), None)
            if column is not None:
                rec.send_columns(p.markers[which], indexes=time_column(t_ev),
                                 columns=rr.Scalars.columns(scalars=np.asarray(series[column][1])[idx]))

    send_eclipse_events(rec, t_S, S, eclipses, "ν S0", mark)


def lit_face(f: Frames3D, a) -> np.ndarray | None:
    """Per frame, which face of panel ``a`` the sun lights: +1 the +n face, −1 the −n face, 0 none (eclipse or
    edge-on); None when the sun's direction is unknown.  s_B = C(q)ᵀ s_N."""
    from ..model.spacecraft.incidence import dcm

    if f.sun is None:
        return None
    s_B = np.einsum("kji,kj->ki", dcm(f.quaternion), np.asarray(f.sun, dtype=float))
    face = np.sign(s_B @ a.directions[0]).astype(int)
    return face if f.lit is None else np.where(np.asarray(f.lit, bool), face, 0)


def _send_panel(rec, index, scene: Scene3D, i: int, f: Frames3D) -> None:
    """Panel i as two surfaces a hair apart along ±n, the sunlit one in the appendage's colour, the other dark."""
    import rerun as rr

    a = scene.appendages[i]
    verts = scene.panel_surface(i, a.stations(), f.deflection[a.name])
    face = lit_face(f, a)
    for entity, sign in ((B3.panel_entity(a.name, 1), 1), (B3.panel_entity(a.name, -1), -1)):
        shifted = verts + sign * B3.FACE_GAP * scene.extent * a.directions[0]
        rec.send_columns(entity, indexes=index, columns=rr.Mesh3D.columns(
            vertex_positions=shifted.reshape(-1, 3)).partition([verts.shape[1]] * len(verts)))
        lit = np.ones(len(verts), bool) if face is None else face == sign
        colors = np.where(lit[:, None], B3.appendage_color(i), B3.unlit_color(i)).astype(np.uint8)
        rec.send_columns(entity, indexes=index, columns=rr.Mesh3D.columns(albedo_factor=colors))


def _send_frames3d(rec, f: Frames3D, scene: Scene3D) -> None:
    import rerun as rr

    index = time_column(f.t_ns)
    for entity, q in ((B3.BODY, f.quaternion), (B3.GHOST, f.ghost)):
        xyzw = np.asarray(q, dtype=float)[:, [1, 2, 3, 0]]  # Rerun stores quaternions as (x, y, z, w)
        rec.send_columns(entity, indexes=index, columns=rr.Transform3D.columns(quaternion=xyzw))
    for i, a in enumerate(scene.appendages):
        if a.name in f.deflection:
            x = a.stations()
            strips = scene.polyline(i, x, f.deflection[a.name])
            rec.send_columns(B3.appendage_entity(a.name), indexes=index,
                             columns=rr.LineStrips3D.columns(strips=strips))
            if a.kind == "panel":
                _send_panel(rec, index, scene, i, f)
    rec.send_columns(B3.OVERLAY3D, indexes=index, columns=rr.TextDocument.columns(text=f.text))
    if f.sun is not None:
        E = scene.extent
        s = np.asarray(f.sun, dtype=float)
        lit = np.ones(len(s), bool) if f.lit is None else np.asarray(f.lit, bool)
        arrows = rr.Arrows3D.columns(origins=1.25 * E * s[lit], vectors=-0.45 * E * s[lit])
        rec.send_columns(B3.SUN3D, indexes=index, columns=arrows.partition(lit.astype(np.int32)))

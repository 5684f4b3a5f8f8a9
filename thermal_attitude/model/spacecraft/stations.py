"""Deflection of every appendage at stations along it, in its own bending directions (the planar ``v_0.25L`` …).

w_d(x) = −M_T,d x²/(2EI) + Σ_n q_n φ_n(x) (Eq 14 and 17) along bending direction
b_d, at x = f L for f in :data:`STATION_FRACTIONS` (the last is the tip).  A
panel has one direction (its normal), a boom two (suffixes ``_1``, ``_2``).
The batch run reports them so that a log carries the deflected shape, not the
tip only.
"""

from __future__ import annotations

import numpy as np

from .dynamics import SpacecraftModel

STATION_FRACTIONS = (0.25, 0.5, 0.75, 1.0)
"""Stations x/L (as the planar engine's ``v_0.25L``, ``v_0.5L``, ``v_0.75L`` and the tip)."""


def station_name(fraction: float) -> str:
    """``v_0.25L`` … ``v_L``: the column stem of station x = fraction L."""
    return "v_L" if fraction == 1.0 else f"v_{fraction:g}L"


def direction_suffixes(n_dir: int) -> tuple[str, ...]:
    """Column suffix of each bending direction: ``""`` for a panel, ``"_1"``, ``"_2"`` for a boom."""
    return ("",) if n_dir == 1 else tuple(f"_{j + 1}" for j in range(n_dir))


def station_column_names(model: SpacecraftModel) -> list[str]:
    """``<name>.v_0.25L<suffix>`` … per appendage, direction and station, in the order of :func:`station_columns`.

    Parameters
    ----------
    model : SpacecraftModel

    Returns
    -------
    list of str
        One column per appendage, bending direction and station of :data:`STATION_FRACTIONS`.
    """
    return [f"{g.name}.{station_name(f)}{s}" for g in model.appendages for s in direction_suffixes(g.n_dir)
            for f in STATION_FRACTIONS]


def station_rows(model: SpacecraftModel) -> np.ndarray:
    """The linear map from the state to the station deflections (Eq 14 and 17 at x = f L).

    Parameters
    ----------
    model : SpacecraftModel

    Returns
    -------
    numpy.ndarray
        Y (n_columns, n_state): the deflections along each bending direction are Y @ z, m, in the order of
        :func:`station_column_names`.
    """
    rows = []
    for i, g in enumerate(model.appendages):
        Y = model.deflection_map(i, np.array(STATION_FRACTIONS) * g.app.L)  # (n_x, 3, n_state), B
        rows += [np.einsum("c,xcn->xn", b, Y) for b in g.directions]
    return np.vstack(rows)


def station_columns(model: SpacecraftModel, Z: np.ndarray) -> dict[str, np.ndarray]:
    """The station deflections of states Z (K, n_state): {column: (K,)}, m along each bending direction.

    Parameters
    ----------
    model : SpacecraftModel
    Z : (K, n_state) states z.

    Returns
    -------
    dict
        :func:`station_column_names` → deflection at each sample, m.
    """
    values = station_rows(model) @ np.asarray(Z, dtype=float).T
    return dict(zip(station_column_names(model), values, strict=True))

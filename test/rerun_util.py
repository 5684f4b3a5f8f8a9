"""Reading a saved .rrd back for the tests: entity columns, static components, and the blueprint's views by tab."""

from __future__ import annotations

import warnings

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
from rerun.chunk import RrdReader

from thermal_attitude.viz.blueprint import TIMELINE


def column(path, entity: str, component: str) -> tuple[np.ndarray, list]:
    """(sim_time ns, rows) of one component of an entity, in time order (rows where it is logged, even empty)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        store = RrdReader(path).stream().collect()
    table = store.reader(index=TIMELINE, contents=f"/{entity}").to_arrow_table()
    name = f"/{entity}:{component}"
    table = table.filter(pc.is_valid(table[name])).sort_by(TIMELINE)
    return table[TIMELINE].cast(pa.int64()).to_numpy(), table[name].to_pylist()


def static(path, entity: str, component: str):
    """The value of a static component of the recording."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        chunks = list(RrdReader(path).stream().to_chunks())
    for chunk in chunks:
        batch = chunk.to_record_batch()
        if batch.schema.metadata[b"rerun:entity_path"].decode() == f"/{entity}" and component in batch.schema.names:
            return batch.column(component).to_pylist()[-1]
    raise AssertionError(f"no static {component} on /{entity}")


def blueprint_count(path) -> int:
    """How many blueprints the file holds (a live run sends one more each time its fitted ranges grow)."""
    return len(RrdReader(path).blueprints())


def _blueprints_in_order(reader) -> list:
    """The file's blueprints in the order they were sent (by log time; the reader lists them by recording id)."""
    def sent(store):
        times = [t for chunk in reader.stream(store=store).to_chunks()
                 for t in chunk.to_record_batch().column("log_time").to_pylist()]
        return min(times)

    return sorted(reader.blueprints(), key=sent)


def blueprint_entities(path, which: int = 0) -> dict[str, dict]:
    """Every entity of the file's blueprint number ``which`` in the order sent (−1: the last) → its components
    (last value)."""
    reader = RrdReader(path)
    stores = reader.blueprints()
    store = stores[0] if len(stores) == 1 else _blueprints_in_order(reader)[which]
    entities: dict[str, dict] = {}
    for chunk in reader.stream(store=store).to_chunks():
        batch = chunk.to_record_batch()
        entity = batch.schema.metadata[b"rerun:entity_path"].decode()
        entities.setdefault(entity, {}).update({n: batch.column(n).to_pylist()[-1] for n in batch.schema.names
                                                if ":" in n})
    return entities


def containers(path) -> dict[str, dict]:
    """Containers of the blueprint by path (``container/<id>``)."""
    return {e.lstrip("/"): p for e, p in blueprint_entities(path).items() if "ContainerBlueprint:container_kind" in p}


def views(path, which: int = 0) -> list[dict]:
    """Every view: its components merged with its property entities, plus ``name``, ``kind`` and ``tab`` (the
    display name of the nearest named container holding it, or None)."""
    entities = blueprint_entities(path, which)
    parent = {child: e.lstrip("/") for e, p in entities.items()
              for child in p.get("ContainerBlueprint:contents") or []}
    out = []
    for entity, props in entities.items():
        if "ViewBlueprint:display_name" not in props:
            continue
        merged = dict(props)
        for sub, sub_props in entities.items():
            if sub.startswith(entity + "/"):
                merged.update(sub_props)
        tab, node = None, parent.get(entity.lstrip("/"))
        while node is not None and tab is None:
            tab = (entities.get(f"/{node}", {}).get("ContainerBlueprint:display_name") or [None])[0]
            node = parent.get(node)
        merged.update(name=props["ViewBlueprint:display_name"][0], kind=props["ViewBlueprint:class_identifier"][0],
                      tab=tab)
        out.append(merged)
    return out


def plots(path, tab: str, which: int = 0) -> dict[str, dict]:
    """The time-series views of one tab by name (of blueprint number ``which``)."""
    return {v["name"]: v for v in views(path, which) if v["kind"] == "TimeSeries" and v["tab"] == tab}

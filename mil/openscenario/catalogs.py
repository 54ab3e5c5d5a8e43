"""CatalogReferences: the entry from a catalog file in the scenario's CatalogLocations.

`<CatalogLocations><VehicleCatalog><Directory path="..."/>` names a folder (relative to the
scenario file); every `.xosc` file there holding `<Catalog name="...">` is searched for the
entry. The entry's ParameterDeclarations take the reference's ParameterAssignments.
"""

from __future__ import annotations

from pathlib import Path

from lxml import etree

from mil.openscenario.params import Parameters, convert
from mil.openscenario.xml import Reader, parse, refuse

KINDS = {
    "VehicleCatalog": "Vehicle",
    "PedestrianCatalog": "Pedestrian",
    "MiscObjectCatalog": "MiscObject",
    "ControllerCatalog": "Controller",
    "ManeuverCatalog": "Maneuver",
    "EnvironmentCatalog": "Environment",
    "TrajectoryCatalog": "Trajectory",
    "RouteCatalog": "Route",
}


class Catalogs:
    """The catalog folders of one scenario file."""

    def __init__(self, scenario: etree._Element, base: Path, reader: Reader) -> None:
        self.folders: list[Path] = []
        locations = scenario.find("CatalogLocations")
        for loc in [] if locations is None else list(locations):
            if not isinstance(loc.tag, str):
                continue
            if loc.tag not in KINDS:
                raise refuse(loc, f"not a catalog location ({', '.join(KINDS)})")
            folder = loc.find("Directory")
            if folder is None:
                raise refuse(loc, "missing <Directory path=...>")
            path = (base / reader.string(folder, "path")).resolve()
            if not path.is_dir():
                raise refuse(folder, f"catalog folder {path} does not exist")
            self.folders.append(path)

    def entry(self, ref: etree._Element, reader: Reader) -> tuple[etree._Element, Reader]:
        """The referenced entry and a reader with its parameters (declared, then assigned)."""
        catalog, name = reader.string(ref, "catalogName"), reader.string(ref, "entryName")
        for folder in self.folders:
            for file in sorted(folder.glob("*.xosc")):
                root = parse(file)
                cat = root.find("Catalog")
                if cat is None or cat.get("name") != catalog:
                    continue
                for entry in cat:
                    if isinstance(entry.tag, str) and entry.get("name") == name:
                        return entry, _entry_reader(entry, ref, reader)
        where = ", ".join(str(f) for f in self.folders) or "no CatalogLocations"
        raise refuse(ref, f"no entry {name!r} in a catalog {catalog!r} (searched: {where})")


def _entry_reader(entry: etree._Element, ref: etree._Element, reader: Reader) -> Reader:
    params = Parameters()
    assigned = {}
    for a in ref.findall("ParameterAssignments/ParameterAssignment"):
        assigned[reader.string(a, "parameterRef")] = reader.raw(a, "value")
    declared = entry.findall("ParameterDeclarations/ParameterDeclaration")
    names = {d.get("name") for d in declared}
    for unknown in sorted(set(assigned) - names):
        raise refuse(ref, f"assigns parameter {unknown!r}, which the entry does not declare")
    inner = Reader(params)
    for d in declared:
        name = d.get("name")
        try:
            value = assigned[name] if name in assigned else inner.raw(d, "value")
            params.values[name] = convert(d.get("parameterType", "string"), value)
        except ValueError as exc:
            raise refuse(d, f"parameter {name}: {exc}") from None
    return inner

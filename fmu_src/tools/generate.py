"""Generate modelDescription.xml, buildDescription.xml and the C variable table from variables.csv.

Run by CMake at build time (stdlib only), so the FMU's interface has one source of truth:
    python generate.py --table variables.csv --out DIR --source src/a.c --source ...
The GUID is a hash of the table and every source file, so any change gives a new GUID.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import sys
import uuid
from pathlib import Path
from xml.sax.saxutils import quoteattr

MODEL_IDENTIFIER = "VehiclePlant"
DESCRIPTION = (
    "14-DOF-lite passenger-car plant: sprung body (6), wheel spins (4), unsprung vertical (4); "
    "Magic Formula tires with combined slip and relaxation, brake system with dead time, "
    "build-up and ABS, steering actuator with lag and rate limit"
)
# SI base-unit exponents (kg, m, s, rad) of every unit the table may use.
UNITS = {
    "1": {},
    "m": {"m": 1},
    "m2": {"m": 2},
    "s": {"s": 1},
    "kg": {"kg": 1},
    "rad": {"rad": 1},
    "1/rad": {"rad": -1},
    "1/s": {"s": -1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad/s": {"rad": 1, "s": -1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "N.m/rad": {"kg": 1, "m": 2, "s": -2, "rad": -1},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "kg.m2": {"kg": 1, "m": 2},
    "kg/m3": {"kg": 1, "m": -3},
}
CAUSALITIES = {"input", "output", "parameter"}
LOG_CATEGORIES = {
    "logStatusWarning": "Warnings",
    "logStatusError": "Errors (always reported)",
    "logEvents": "Initialization summary and ABS activity",
    "logAll": "All messages",
}


class TableError(Exception):
    pass


def read_table(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    seen_names: set[str] = set()
    seen_vrs: set[int] = set()
    for line, row in enumerate(rows, start=2):
        where = f"{path}:{line}"
        name = row["name"]
        if not name.isidentifier() or name in seen_names:
            raise TableError(f"{where}: name {name!r} is not a unique identifier")
        vr = int(row["vr"])
        if vr in seen_vrs or not 0 <= vr < 4096:
            raise TableError(f"{where}: value reference {vr} is not unique or out of 0..4095")
        if row["causality"] not in CAUSALITIES:
            raise TableError(f"{where}: causality {row['causality']!r} not in {CAUSALITIES}")
        if row["unit"] not in UNITS:
            raise TableError(f"{where}: unit {row['unit']!r} is not defined in generate.py")
        if not row["description"].strip():
            raise TableError(f"{where}: {name} has no description")
        has_start = row["causality"] != "output"
        if has_start:
            start, lo, hi = float(row["start"]), float(row["min"]), float(row["max"])
            if not lo <= start <= hi:
                raise TableError(f"{where}: start {start} of {name} outside [{lo}, {hi}]")
        seen_names.add(name)
        seen_vrs.add(vr)
    return rows


def guid(table: Path, sources: list[Path]) -> str:
    digest = hashlib.sha256(table.read_bytes())
    for src in sorted(sources, key=lambda p: p.name):
        digest.update(src.name.encode())
        digest.update(src.read_bytes())
    return "{" + str(uuid.UUID(bytes=digest.digest()[:16], version=4)) + "}"


def model_description(rows: list[dict[str, str]], guid_: str, sources: list[str]) -> str:
    out = ['<?xml version="1.0" encoding="UTF-8"?>']
    out.append(
        f'<fmiModelDescription fmiVersion="2.0" modelName="{MODEL_IDENTIFIER}" guid="{guid_}"'
        f' description={quoteattr(DESCRIPTION)} generationTool="fmu_src/tools/generate.py"'
        ' variableNamingConvention="flat" numberOfEventIndicators="0">'
    )
    out.append(
        f'  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" needsExecutionTool="false"'
        ' canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false"'
        ' maxOutputDerivativeOrder="0" canRunAsynchronuously="false"'
        ' canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="false"'
        ' canGetAndSetFMUstate="true" canSerializeFMUstate="true"'
        ' providesDirectionalDerivative="false">'
    )
    out.append("    <SourceFiles>")
    out += [f'      <File name="{name}"/>' for name in sources]
    out.append("    </SourceFiles>")
    out.append("  </CoSimulation>")
    out.append("  <UnitDefinitions>")
    for unit in sorted({row["unit"] for row in rows}):
        exps = " ".join(f'{k}="{v}"' for k, v in UNITS[unit].items())
        out.append(f'    <Unit name="{unit}"><BaseUnit {exps}/></Unit>')
    out.append("  </UnitDefinitions>")
    out.append("  <LogCategories>")
    out += [
        f'    <Category name="{name}" description="{text}"/>'
        for name, text in LOG_CATEGORIES.items()
    ]
    out.append("  </LogCategories>")
    out.append('  <DefaultExperiment startTime="0.0" stopTime="10.0" stepSize="0.01"/>')
    out.append("  <ModelVariables>")
    for index, row in enumerate(rows, start=1):
        causality = row["causality"]
        variability = "fixed" if causality == "parameter" else "continuous"
        attrs = (
            f'name="{row["name"]}" valueReference="{row["vr"]}" causality="{causality}"'
            f' variability="{variability}" description={quoteattr(row["description"])}'
        )
        real = f'unit="{row["unit"]}"'
        if causality != "output":
            real += f' start="{float(row["start"])!r}" min="{float(row["min"])!r}"'
            real += f' max="{float(row["max"])!r}"'
        out.append(f"    <!-- {index} -->")
        out.append(f"    <ScalarVariable {attrs}>")
        out.append(f"      <Real {real}/>")
        out.append("    </ScalarVariable>")
    out.append("  </ModelVariables>")
    outputs = [i for i, row in enumerate(rows, start=1) if row["causality"] == "output"]
    out.append("  <ModelStructure>")
    out.append("    <Outputs>")
    # Outputs are computed at the end of each step: no direct feedthrough from the inputs.
    out += [f'      <Unknown index="{i}" dependencies=""/>' for i in outputs]
    out.append("    </Outputs>")
    out.append("    <InitialUnknowns>")
    out += [f'      <Unknown index="{i}"/>' for i in outputs]
    out.append("    </InitialUnknowns>")
    out.append("  </ModelStructure>")
    out.append("</fmiModelDescription>")
    return "\n".join(out) + "\n"


def build_description(sources: list[str]) -> str:
    files = "\n".join(f'      <SourceFile name="{name}"/>' for name in sources)
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<fmiBuildDescription fmiVersion="3.0">\n'
        f'  <BuildConfiguration modelIdentifier="{MODEL_IDENTIFIER}">\n'
        '    <SourceFileSet language="C11">\n'
        f"{files}\n"
        "    </SourceFileSet>\n"
        "  </BuildConfiguration>\n"
        "</fmiBuildDescription>\n"
    )


def c_header(rows: list[dict[str, str]], guid_: str) -> str:
    lines = [
        "/* Generated by fmu_src/tools/generate.py from variables.csv: do not edit. */",
        "#ifndef VM_VARIABLES_H",
        "#define VM_VARIABLES_H",
        "",
        "#include <stddef.h>",
        "",
        '#include "vm_model.h"',
        "",
        f'#define VM_MODEL_IDENTIFIER "{MODEL_IDENTIFIER}"',
        f'#define VM_GUID "{guid_}"',
        f"#define VM_N_VARIABLES {len(rows)}",
        f"#define VM_VR_LIMIT {max(int(r['vr']) for r in rows) + 1}",
        "",
    ]
    lines += [f"#define VM_VR_{r['name'].upper()} {r['vr']}u" for r in rows]
    lines += [
        "",
        "typedef enum { VM_INPUT, VM_OUTPUT, VM_PARAMETER } VmCausality;",
        "",
        "typedef struct {",
        "    unsigned int vr;",
        "    VmCausality causality;",
        "    size_t offset; /* of the double inside VmModel */",
        "    double min, max;",
        "    const char *name;",
        "} VmVariable;",
        "",
        "#if defined(__GNUC__)",
        "#pragma GCC visibility push(hidden)",
        "#endif",
        "extern const VmVariable vm_variables[VM_N_VARIABLES];",
        "/* The variable with value reference vr, or NULL. */",
        "const VmVariable *vm_find_variable(unsigned int vr);",
        "/* Sets every parameter and input to its start value. */",
        "void vm_set_start_values(VmModel *m);",
        "#if defined(__GNUC__)",
        "#pragma GCC visibility pop",
        "#endif",
        "",
        "#endif",
    ]
    return "\n".join(lines) + "\n"


def c_source(rows: list[dict[str, str]]) -> str:
    causality = {"input": "VM_INPUT", "output": "VM_OUTPUT", "parameter": "VM_PARAMETER"}
    lines = [
        "/* Generated by fmu_src/tools/generate.py from variables.csv: do not edit. */",
        '#include "vm_variables.h"',
        "",
        "#include <math.h>",
        "",
        "const VmVariable vm_variables[VM_N_VARIABLES] = {",
    ]
    for r in rows:
        if r["causality"] == "output":
            lo, hi = "-HUGE_VAL", "HUGE_VAL"
        else:
            lo, hi = repr(float(r["min"])), repr(float(r["max"]))
        lines.append(
            f"    {{{r['vr']}u, {causality[r['causality']]}, offsetof(VmModel, {r['field']}),"
            f' {lo}, {hi}, "{r["name"]}"}},'
        )
    lines += ["};", "", "static const short vr_index[VM_VR_LIMIT] = {"]
    index = [-1] * (max(int(r["vr"]) for r in rows) + 1)
    for i, r in enumerate(rows):
        index[int(r["vr"])] = i
    for start in range(0, len(index), 16):
        lines.append("    " + ", ".join(str(v) for v in index[start : start + 16]) + ",")
    lines += [
        "};",
        "",
        "const VmVariable *vm_find_variable(unsigned int vr) {",
        "    if (vr >= VM_VR_LIMIT || vr_index[vr] < 0) {",
        "        return NULL;",
        "    }",
        "    return &vm_variables[vr_index[vr]];",
        "}",
        "",
        "void vm_set_start_values(VmModel *m) {",
    ]
    lines += [
        f"    m->{r['field']} = {float(r['start'])!r};" for r in rows if r["causality"] != "output"
    ]
    lines += ["}"]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--table", type=Path, required=True)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--source", type=Path, action="append", default=[])
    args = parser.parse_args(argv)
    try:
        rows = read_table(args.table)
    except (TableError, KeyError, ValueError) as exc:
        print(f"generate.py: {exc}", file=sys.stderr)
        return 1
    # The sources as they appear in the FMU's sources/ folder (generated files included).
    names = sorted({p.name for p in args.source} | {"vm_variables.c"})
    guid_ = guid(args.table, args.source)
    args.out.mkdir(parents=True, exist_ok=True)
    files = {
        "modelDescription.xml": model_description(
            rows, guid_, [n for n in names if n.endswith(".c")]
        ),
        "buildDescription.xml": build_description([n for n in names if n.endswith(".c")]),
        "vm_variables.h": c_header(rows, guid_),
        "vm_variables.c": c_source(rows),
    }
    for name, text in files.items():
        target = args.out / name
        if not target.exists() or target.read_text(encoding="utf-8") != text:
            target.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())

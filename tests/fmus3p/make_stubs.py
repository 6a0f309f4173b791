"""Write fmi3_stubs.c: every FMI 3.0 function the tiny FMUs do not implement, returning an
error, so that hosts that resolve every symbol (FMPy) can load them. Reads the
fmi3FunctionTypes.h that FMPy ships.

    python tests/fmus3p/make_stubs.py OUT.c
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import fmpy

IMPLEMENTED = {
    "fmi3InstantiateCoSimulation",
    "fmi3FreeInstance",
    "fmi3GetVersion",
    "fmi3SetDebugLogging",
    "fmi3EnterInitializationMode",
    "fmi3ExitInitializationMode",
    "fmi3Terminate",
    "fmi3Reset",
    "fmi3DoStep",
    "fmi3GetFloat64",
    "fmi3SetFloat64",
    "fmi3GetInt32",
    "fmi3SetInt32",
    "fmi3GetBoolean",
    "fmi3SetBoolean",
}


def stubs() -> str:
    header = (Path(fmpy.__file__).parent / "c-code" / "fmi3FunctionTypes.h").read_text()
    out = ['#include "fmi3Functions.h"', "#include <stddef.h>"]
    for ret, name, args in re.findall(r"typedef\s+([\w\s\*]+?)\s*(fmi3\w+)TYPE\s*\((.*?)\);", header, re.S):
        if name in IMPLEMENTED or "Callback" in name:
            continue
        params = [a.strip() for a in args.split(",") if a.strip() and a.strip() != "void"]
        names = [re.findall(r"(\w+)\s*(?:\[\])?$", p)[0] for p in params]
        unused = " ".join(f"(void){n};" for n in names)
        if ret.strip() == "fmi3Status":
            body = f"{unused} return fmi3Error;"
        elif ret.strip() == "void":
            body = unused
        else:
            body = f"{unused} return NULL;"
        out.append(f"{ret.strip()} {name}({', '.join(params) or 'void'}) {{ {body} }}")
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    Path(sys.argv[1]).write_text(stubs())

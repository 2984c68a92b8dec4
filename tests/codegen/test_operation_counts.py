"""The operation counts the generated C states in its comments are the operations its bodies perform:
every operation is one numbered temporary (c_printer), so each "N operations" comment must equal the
number of temporaries in the body it heads, and the hoisted closed loop's comment must name the counts
of the pre and core bodies it runs."""

import re

import pytest
from conftest import MODULES, ROOT

# a comment ending in "N operation(s) */", then one function definition up to its closing brace
COUNTED = re.compile(r"/\* ([^\n]*?): (\d+) operations? \*/\n\w+ int (\w+)\(.*?\n\}\n", re.S)
TEMPORARY = re.compile(r"_real t\d+ = ")
HOISTED = re.compile(r": pre \((\d+) operations?, the parameters' part\) then core \((\d+)\) \*/\n\w+ int (\w+)\(")


def _body(src: str, signature: str) -> str:
    start = src.index(signature)
    return src[start:src.index("\n}\n", start)]


def counted_functions(src: str) -> list[tuple[str, int, int]]:
    """(function, the count its comment states, the temporaries of its body) for each counted function."""
    return [(m.group(3), int(m.group(2)), len(TEMPORARY.findall(m.group(0)))) for m in COUNTED.finditer(src)]


@pytest.mark.parametrize("name", [*MODULES, "potentials"])
def test_each_stated_count_is_the_bodys_operations(name):
    src = (ROOT / "generated" / name / f"{name}.c").read_text()
    found = counted_functions(src)
    assert len(found) >= 5
    assert [(f, stated) for f, stated, n in found if stated != n] == []
    hoisted = HOISTED.search(src)
    if hoisted is None:
        return
    pre, core = int(hoisted.group(1)), int(hoisted.group(2))
    prefix = hoisted.group(3).removesuffix("_closed_loop_rhs")
    assert len(TEMPORARY.findall(_body(src, f"static void {prefix}_closed_loop_pre("))) == pre
    assert len(TEMPORARY.findall(_body(src, f"static void {prefix}_closed_loop_core("))) == core
    assert f" * pre: {pre} operation" in src and f"The rest of closed_loop_rhs: {core} operation" in src


def test_a_wrong_count_is_found():
    src = ("/* f: 2 operations */\nX_API int f(const x_real* a, x_real* out) {\n"
           "  const x_real t0 = (a[0]*a[1]);\n  out[0] = t0;\n  return 0;\n}\n")
    assert counted_functions(src) == [("f", 2, 1)]

"""The named parameter packs and the state layout (``cablescaffold.packs``, ``sim/state.py``).

One field list per pack gives the named tuple the kernels take and the C struct the firmware
uses: the C side is checked by compiling the generated header with the system C compiler
(C99, warnings as errors) and reading every field's ``offsetof`` against
:meth:`Pack.c_layout`, so a protocol that packs fields by that layout matches the struct.
"""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

from cablescaffold import packs
from cablescaffold.model.rig import load_rig
from cablescaffold.packs import CONTROLLER, PACKS, PLANT, REFERENCE, STATE, WINCH, c_header
from cablescaffold.sim import state as compiled_state
from cablescaffold.sim.plant import plant_params

RIG = load_rig("paper")
C_PACKS = [p for p in PACKS if p.c_fields()]


@pytest.mark.parametrize("pack", PACKS, ids=[p.name for p in PACKS])
def test_named_tuple_is_the_field_list(pack):
    assert pack.type._fields == pack.names
    assert getattr(packs, pack.name) is pack.type  # importable by name (numba's cache)
    assert pack.type.__module__ == "cablescaffold.packs"
    for f in pack.fields:  # every field documented with a unit
        assert f.unit and f.doc, f


def test_make_checks_names_shapes_and_finiteness():
    good = {f.name: 1.0 for f in CONTROLLER.fields}
    p = CONTROLLER.make(4, **good)
    assert p.kp.shape == (4,) and p.kp.flags.c_contiguous and p.kp.flags.writeable
    assert isinstance(p.dt, float)
    with pytest.raises(ValueError, match="missing fields \\['kp'\\]"):
        CONTROLLER.make(4, **{k: v for k, v in good.items() if k != "kp"})
    with pytest.raises(ValueError, match="unknown fields \\['kq'\\]"):
        CONTROLLER.make(4, **good, kq=1.0)
    with pytest.raises(ValueError, match="ControllerParams.kp: expected shape \\(4,\\)"):
        CONTROLLER.make(4, **{**good, "kp": [1.0, 2.0]})
    with pytest.raises(ValueError, match="ControllerParams.ki: must be finite"):
        CONTROLLER.make(4, **{**good, "ki": np.nan})


def test_make_copies_read_only_inputs_and_keeps_writeable_ones():
    """A read-only array (a rig's) is copied: the kernels see one array type everywhere."""
    p = plant_params(RIG, np.ones(4))
    assert all(getattr(p, k).flags.writeable for k in ("anchors", "EA", "r", "l0_zero"))
    mine = np.arange(4.0)
    values = {f.name: 1.0 if f.shape == "scalar" else mine for f in CONTROLLER.fields}
    assert CONTROLLER.make(4, **values).kp is mine


def test_plant_pack_carries_the_winch_pack():
    """The plant reads the winch's fields under the same names (one winch model)."""
    winch = {f.name for f in WINCH.fields} - {"vmax"}
    assert winch <= set(PLANT.names)
    p = plant_params(RIG, np.ones(4))
    np.testing.assert_array_equal(p.J, RIG.pulley_inertia + RIG.rotor_inertia * RIG.gear_ratio**2)
    np.testing.assert_array_equal(p.J_inv * p.J, np.ones(4))


def test_table_packs_rows():
    t = REFERENCE.table(5, 4, length=np.ones((5, 4)), voltage_ff=0.0, current_ff=0.0,
                        rate=0.0, mode=0)
    assert t.length.shape == t.mode.shape == (5, 4)
    assert t.mode.dtype == np.int64
    assert type(t) is packs.ReferenceTables and t._fields == REFERENCE.names


# --------------------------------------------------------------------------------------------
# state layout
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("n", [3, 4, 8])
def test_state_layout_blocks_tile_the_vector(n):
    m = STATE.size(n)
    assert m == 6 + 3 * n
    covered = np.zeros(m, int)
    for name in (*STATE.platform, *STATE.per_cable):
        covered[STATE.slice(name, n)] += 1
    np.testing.assert_array_equal(covered, 1)  # every entry in exactly one part
    X = np.arange(m, dtype=float)
    v = STATE.view(X, n)
    assert v.theta == 2 and v.omega == 5
    np.testing.assert_array_equal(v.current, X[STATE.slice("current", n)])
    np.testing.assert_array_equal(X[STATE.slice("pose", n)], [v.x, v.y, v.theta])
    with pytest.raises(ValueError, match=f"expected length {m}"):
        STATE.view(np.zeros(m + 1), n)


@pytest.mark.parametrize("n", [3, 4, 8])
def test_compiled_offsets_are_the_layout(n):
    for i in range(n):
        assert compiled_state.i_q.py_func(n, i) == STATE.start("q", n) + i
        assert compiled_state.i_qd.py_func(n, i) == STATE.start("qd", n) + i
        assert compiled_state.i_current.py_func(n, i) == STATE.start("current", n) + i
    assert [compiled_state.I_X, compiled_state.I_OMEGA] == [STATE.start("x", n),
                                                          STATE.start("omega", n)]


# --------------------------------------------------------------------------------------------
# the C mirror
# --------------------------------------------------------------------------------------------


def _compile_and_run(tmp_path, source: str) -> str:
    cc = shutil.which("cc") or shutil.which("gcc")
    assert cc, "a C compiler (cc or gcc) is needed: apt-get install gcc"
    (tmp_path / "cs_packs.h").write_text(c_header(4))
    (tmp_path / "main.c").write_text(source)
    exe = tmp_path / "layout"
    subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic",
                    "-I", str(tmp_path), str(tmp_path / "main.c"), "-o", str(exe)],
                   check=True, capture_output=True, text=True)
    return subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout


def test_c_header_compiles_and_matches_the_layout(tmp_path):
    lines = ['#include <stddef.h>', '#include <stdio.h>', '#include "cs_packs.h"',
             "int main(void) {"]
    for p in C_PACKS:
        lines.append(f'    printf("{p.name} size %u\\n", (unsigned)sizeof({p.c_name}));')
        for f in p.c_fields():
            lines.append(f'    printf("{p.name} {f.name} %u\\n", '
                         f'(unsigned)offsetof({p.c_name}, {f.name}));')
    lines += ["    return 0;", "}"]
    out = _compile_and_run(tmp_path, "\n".join(lines) + "\n")
    got = {tuple(line.split()[:2]): int(line.split()[2]) for line in out.splitlines()}
    for p in C_PACKS:
        offsets, size = p.c_layout(4)
        assert got[(p.name, "size")] == size
        for name, off in offsets.items():
            assert got[(p.name, name)] == off, (p.name, name)


def test_c_header_lists_every_c_field_with_its_unit():
    text = c_header(4)
    assert "#define CS_MAX_CABLES 4" in text
    for p in C_PACKS:
        assert f"}} {p.c_name};" in text
        for f in p.c_fields():
            assert f" {f.name}" in text and f"/* {f.unit}: {f.doc} */" in text
    assert "cs_plant_params_t" not in text  # host-only packs stay out of C

"""Rig description: the paper preset, the TOML round trip, and every validation error."""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from cablescaffold.errors import InputError, RigError
from cablescaffold.model.rig import (
    SCHEMA,
    Rig,
    load_rig,
    preset_names,
    rig_from_dict,
    rig_to_dict,
    rig_to_toml,
)

PRESET_FILE = resources.files("cablescaffold.model").joinpath("presets", "paper.toml")


# --------------------------------------------------------------------------------------------
# helpers: the preset as dict / text, a minimal TOML writer for edited dicts
# --------------------------------------------------------------------------------------------


def preset_text() -> str:
    return PRESET_FILE.read_text(encoding="utf-8")


def preset_dict() -> dict:
    return tomllib.loads(preset_text())


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(type(v))


def dump_toml(data: dict) -> str:
    """Write a rig dict (top-level values, then one table per section) as TOML text."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for sec, table in data.items():
        if isinstance(table, dict):
            lines.append(f"\n[{sec}]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def write_rig(tmp_path: Path, data: dict, name: str = "rig.toml") -> Path:
    path = tmp_path / name
    path.write_text(dump_toml(data), encoding="utf-8")
    return path


def assert_same_rig(a: Rig, b: Rig) -> None:
    """Every field equal (arrays exactly: floats are written with repr, which round-trips)."""
    for f in dataclasses.fields(Rig):
        if f.name == "source":
            continue
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if isinstance(va, np.ndarray):
            assert va.dtype == vb.dtype, f.name
            np.testing.assert_array_equal(va, vb, err_msg=f.name)
        else:
            assert va == vb, f.name


# --------------------------------------------------------------------------------------------
# the paper preset
# --------------------------------------------------------------------------------------------


def test_preset_listed():
    assert "paper" in preset_names()


def test_paper_table1_values():
    rig = load_rig("paper")
    # Table 1 of the paper; the file holds these decimal literals, so the parsed floats are
    # exactly the same doubles as the literals here.
    assert rig.frame_height == 0.70  # A
    assert rig.frame_width == 0.60  # B
    assert rig.platform_height == 0.028  # a
    assert rig.platform_width == 0.158  # b
    assert rig.mass == 0.1  # m
    assert rig.inertia == 2.617e-4  # I_p
    np.testing.assert_array_equal(rig.pulley_radius, [0.025] * 4)  # r
    np.testing.assert_array_equal(rig.pulley_inertia, [3.125e-5] * 4)  # I
    assert rig.n == 4
    # anchors at the frame corners, attachments at the platform corners (docs/conventions.md,
    # cord table)
    np.testing.assert_array_equal(rig.anchors, [[0, 0.7], [0.6, 0.7], [0, 0], [0.6, 0]])
    np.testing.assert_array_equal(
        rig.attachments, [[-0.079, 0.014], [0.079, 0.014], [-0.079, -0.014], [0.079, -0.014]]
    )


def test_paper_derived_values():
    rig = load_rig("paper")
    assert not rig.t_max_given
    # t_max = torque limit 0.1 N m * gear 20 / r 0.025 m = 80 N; two roundings of ~1e-16 each
    np.testing.assert_allclose(rig.t_max, 80.0, rtol=1e-12, atol=0)
    # weight: m g along -y, one multiplication
    np.testing.assert_allclose(rig.weight, [0.0, -0.981, 0.0], rtol=1e-15, atol=0)
    # winch inertia 3.125e-5 + 3e-6 * 20^2 = 1.23125e-3; three operations of relative error 1e-16
    np.testing.assert_allclose(rig.winch_inertia, 1.23125e-3, rtol=1e-13, atol=0)
    # encoder on the motor: 400 counts * 1 * 20 / (2 pi * 0.025 m); a handful of roundings
    np.testing.assert_allclose(rig.counts_per_meter, 8000 / (2 * np.pi * 0.025), rtol=1e-13,
                               atol=0)
    assert rig.encoder_location == ("motor",) * 4
    assert rig.counts_per_rev.dtype.kind == "i" and rig.decoding.dtype.kind == "i"


def test_paper_notes_kept():
    rig = load_rig("paper")
    assert "Table 1" in rig.notes["frame.width"]
    assert "assumption" in rig.notes["winch.gear_ratio"]
    # every value of the preset has a note
    d = rig_to_dict(rig)
    for sec, table in d.items():
        if isinstance(table, dict):
            for key in table:
                assert rig.notes.get(f"{sec}.{key}"), f"{sec}.{key} has no note"


def test_arrays_read_only_and_rig_frozen():
    rig = load_rig("paper")
    arrays = [f.name for f in dataclasses.fields(Rig) if isinstance(getattr(rig, f.name),
                                                                      np.ndarray)]
    assert len(arrays) >= 20
    for name in arrays:
        a = getattr(rig, name)
        assert not a.flags.writeable, name
        with pytest.raises(ValueError):
            a[0] = a[0]
    with pytest.raises(dataclasses.FrozenInstanceError):
        rig.mass = 1.0  # type: ignore[misc]


def test_load_rig_passes_a_rig_through():
    rig = load_rig("paper")
    assert load_rig(rig) is rig


# --------------------------------------------------------------------------------------------
# round trip
# --------------------------------------------------------------------------------------------


def test_round_trip_paper(tmp_path):
    rig = load_rig("paper")
    path = tmp_path / "paper-copy.toml"
    path.write_text(rig_to_toml(rig), encoding="utf-8")
    back = load_rig(path)
    assert_same_rig(rig, back)
    assert back.notes == rig.notes
    assert back.source == str(path)


def test_round_trip_per_cable_lists_and_given_t_max(tmp_path):
    data = preset_dict()
    data["cables"]["stiffness"] = [900.0, 1000.0, 1100.0, 1200.0]
    data["cables"]["t_max"] = [50.0, 60.0, 70.0, 80.0]
    data["encoder"]["location"] = ["motor", "pulley", "motor", "pulley"]
    data["encoder"]["decoding"] = [1, 2, 4, 4]
    rig = load_rig(write_rig(tmp_path, data))
    assert rig.t_max_given
    np.testing.assert_array_equal(rig.stiffness, [900, 1000, 1100, 1200])
    path2 = tmp_path / "again.toml"
    path2.write_text(rig_to_toml(rig), encoding="utf-8")
    back = load_rig(path2)
    assert_same_rig(rig, back)
    # per-cable encoder: counts per radian differ where the encoder sits on the pulley
    np.testing.assert_allclose(
        back.counts_per_radian,
        np.array([400 * 20, 400 * 2, 1600 * 20, 1600]) / (2 * np.pi),
        rtol=1e-14, atol=0,  # one multiplication and one division each
    )


def test_round_trip_notes_of_a_custom_file(tmp_path):
    """Notes on name and description survive, and values without a note gain none."""
    data = preset_dict()
    text = dump_toml(data)
    text = text.replace('name = "paper"', 'name = "mine"  # my own build', 1)
    text = text.replace("description = ", "# drawn from the shop sketch\ndescription = ", 1)
    text = text.replace("gear_ratio = 20.0", "gear_ratio = 20.0  # [1] measured by counting", 1)
    path = tmp_path / "mine.toml"
    path.write_text(text, encoding="utf-8")
    rig = load_rig(path)
    assert rig.notes == {
        "name": "my own build",
        "description": "drawn from the shop sketch",
        "winch.gear_ratio": "measured by counting",
    }
    path2 = tmp_path / "mine2.toml"
    path2.write_text(rig_to_toml(rig), encoding="utf-8")
    back = load_rig(path2)
    assert_same_rig(rig, back)
    assert back.notes == rig.notes


def test_scalar_broadcast_and_numeric_kinds(tmp_path):
    data = preset_dict()
    data["platform"]["mass"] = 1  # an integer where a float is expected is fine
    data["encoder"]["counts_per_rev"] = 400.0  # an integral float where an int is expected
    rig = load_rig(write_rig(tmp_path, data))
    assert rig.mass == 1.0 and isinstance(rig.mass, float)
    assert rig.counts_per_rev.tolist() == [400] * 4
    assert rig.stiffness.shape == (4,)


# --------------------------------------------------------------------------------------------
# validation errors
# --------------------------------------------------------------------------------------------


def setv(sec, key, value):
    def edit(d):
        if sec is None:
            d[key] = value
        else:
            d[sec][key] = value

    return edit


def delv(sec, key=None):
    def edit(d):
        if key is None:
            del d[sec]
        else:
            del d[sec][key]

    return edit


def edit_points(key, index, value):
    def edit(d):
        d["cables"][key][index] = value

    return edit


def keep_cables(count):
    def edit(d):
        d["cables"]["anchors"] = d["cables"]["anchors"][:count]
        d["cables"]["attachments"] = d["cables"]["attachments"][:count]

    return edit


def several(*edits):
    def edit(d):
        for e in edits:
            e(d)

    return edit


def replace_section(sec, value):
    def edit(d):
        d[sec] = value

    return edit


NAN, INF = float("nan"), float("inf")

BAD_RIGS = [
    # missing
    pytest.param(delv("platform", "mass"), r"missing key 'platform\.mass'", "platform.mass",
                 id="missing-key"),
    pytest.param(delv("encoder", "location"), r"missing key 'encoder\.location'",
                 "encoder.location", id="missing-key-encoder"),
    pytest.param(delv("motor"), r"missing section \[motor\]", "motor", id="missing-section"),
    # unknown
    pytest.param(setv(None, "colour", "red"), r"unknown key 'colour' at top level", "colour",
                 id="unknown-top-level"),
    pytest.param(setv("frame", "depth", 0.1), r"unknown key 'frame\.depth'", "frame.depth",
                 id="unknown-in-section"),
    pytest.param(setv("winch", "pulley_radus", 0.025), r"unknown key 'winch\.pulley_radus'",
                 "winch.pulley_radus", id="unknown-typo"),
    # wrong type
    pytest.param(replace_section("frame", 3), r"frame: expected a table", "frame",
                 id="section-not-table"),
    pytest.param(setv("platform", "mass", "0.1"),
                 r"platform\.mass: expected a number in kg, got string", "platform.mass",
                 id="string-for-number"),
    pytest.param(setv("frame", "width", True), r"frame\.width: expected a number in m, got boolean",
                 "frame.width", id="bool-for-number"),
    pytest.param(setv("encoder", "counts_per_rev", True),
                 r"encoder\.counts_per_rev: expected an integer, got boolean",
                 "encoder.counts_per_rev", id="bool-for-int"),
    pytest.param(setv("encoder", "counts_per_rev", 400.5),
                 r"encoder\.counts_per_rev: expected an integer", "encoder.counts_per_rev",
                 id="fraction-for-int"),
    pytest.param(setv("encoder", "location", 1), r"encoder\.location: expected a string",
                 "encoder.location", id="number-for-string"),
    pytest.param(setv(None, "name", 5), r"name: expected a string", "name",
                 id="name-not-string"),
    pytest.param(setv("cables", "stiffness", [1000.0, "stiff", 1000.0, 1000.0]),
                 r"cables\.stiffness: expected a number in N, got string", "cables.stiffness",
                 id="string-in-per-cable-list"),
    pytest.param(setv("cables", "anchors", "corners"),
                 r"cables\.anchors: expected a list of \[x, y\] pairs", "cables.anchors",
                 id="points-not-list"),
    pytest.param(edit_points("anchors", 0, [0.0]), r"cables\.anchors: entry 1 must be a pair",
                 "cables.anchors", id="point-not-pair"),
    pytest.param(edit_points("attachments", 1, [0.079, "top"]),
                 r"cables\.attachments: entry 2 must be a pair", "cables.attachments",
                 id="point-with-string"),
    # non-finite
    pytest.param(setv("platform", "mass", NAN), r"platform\.mass: must be finite",
                 "platform.mass", id="nan"),
    pytest.param(setv("winch", "pulley_radius", INF), r"winch\.pulley_radius: must be finite",
                 "winch.pulley_radius", id="inf"),
    pytest.param(setv("motor", "resistance", [1.6, 1.6, -INF, 1.6]),
                 r"motor\.resistance: must be finite", "motor.resistance",
                 id="minus-inf-in-list"),
    pytest.param(edit_points("anchors", 0, [NAN, 0.7]), r"cables\.anchors: entry 1 must be finite",
                 "cables.anchors", id="nan-anchor"),
    # non-positive / out of range
    pytest.param(setv("platform", "mass", 0.0), r"platform\.mass: must be positive",
                 "platform.mass", id="zero-mass"),
    pytest.param(setv("platform", "mass", -0.1), r"platform\.mass: must be positive",
                 "platform.mass", id="negative-mass"),
    pytest.param(setv("frame", "width", 0.0), r"frame\.width: must be positive", "frame.width",
                 id="zero-frame-width"),
    pytest.param(setv("platform", "height", -0.01), r"platform\.height: must be positive",
                 "platform.height", id="negative-platform-height"),
    pytest.param(setv("winch", "pulley_radius", 0), r"winch\.pulley_radius: must be positive",
                 "winch.pulley_radius", id="zero-pulley-radius"),
    pytest.param(setv("platform", "inertia", 0.0), r"platform\.inertia: must be positive",
                 "platform.inertia", id="zero-inertia"),
    pytest.param(setv("winch", "pulley_inertia", [3e-5, 3e-5, -3e-5, 3e-5]),
                 r"winch\.pulley_inertia: must be positive", "winch.pulley_inertia",
                 id="negative-pulley-inertia"),
    pytest.param(setv("motor", "rotor_inertia", -1e-6), r"motor\.rotor_inertia: must not be neg",
                 "motor.rotor_inertia", id="negative-rotor-inertia"),
    pytest.param(setv("cables", "damping", -0.5), r"cables\.damping: must not be negative",
                 "cables.damping", id="negative-damping"),
    pytest.param(setv("winch", "gear_ratio", 0.5), r"winch\.gear_ratio: must be at least 1",
                 "winch.gear_ratio", id="gear-ratio-below-1"),
    # cable counts
    pytest.param(keep_cables(2), r"at least 3 cables, got 2", "cables.anchors",
                 id="two-cables"),
    pytest.param(setv("cables", "attachments", [[-0.079, 0.014], [0.079, 0.014],
                                                [-0.079, -0.014]]),
                 r"cables\.attachments has 3 entries but cables\.anchors has 4",
                 "cables.attachments", id="attachments-vs-anchors"),
    pytest.param(setv("cables", "stiffness", [1000.0, 1000.0, 1000.0]),
                 r"cables\.stiffness has 3 values but there are 4 cables", "cables.stiffness",
                 id="per-cable-list-short"),
    pytest.param(setv("encoder", "location", ["motor"] * 5),
                 r"encoder\.location has 5 values but there are 4 cables", "encoder.location",
                 id="per-cable-list-long"),
    # geometry
    pytest.param(edit_points("anchors", 1, [0.0, 0.7]), r"cables 1 and 2 share the anchor",
                 "cables.anchors", id="coincident-anchors"),
    pytest.param(edit_points("attachments", 1, [-0.079, 0.014]),
                 r"cables 1 and 2 share the attachment point", "cables.attachments",
                 id="coincident-attachments"),
    pytest.param(setv("winch", "gear_ratio", 1e200), r"winch inertia .* overflows",
                 "winch.gear_ratio", id="derived-overflow"),
    pytest.param(setv("encoder", "counts_per_rev", 2**40), r"does not fit a 32-bit integer",
                 "encoder.counts_per_rev", id="int-too-large-for-C"),
    pytest.param(edit_points("anchors", 1, [0.7, 0.7]), r"anchor 2 at .* lies outside the",
                 "cables.anchors", id="anchor-outside-frame"),
    pytest.param(setv("platform", "width", 0.61), r"platform: .* does not fit inside",
                 "platform.width", id="platform-wider-than-frame"),
    pytest.param(setv("platform", "height", 0.71), r"platform: .* does not fit inside",
                 "platform.height", id="platform-taller-than-frame"),
    pytest.param(edit_points("attachments", 2, [-0.09, -0.014]),
                 r"attachment 3 at .* lies outside the 0\.158 x 0\.028 m platform",
                 "cables.attachments", id="attachment-outside-platform"),
    # encoder
    pytest.param(setv("encoder", "decoding", 3),
                 r"encoder\.decoding: must be one of 1, 2, 4, got 3", "encoder.decoding",
                 id="bad-decoding"),
    pytest.param(setv("encoder", "location", "gearbox"),
                 r"encoder\.location: must be one of 'motor', 'pulley', got 'gearbox'",
                 "encoder.location", id="bad-location"),
    # driver and tension bounds
    pytest.param(setv("driver", "voltage_drop", 20.0), r"driver\.voltage_drop: must be below",
                 "driver.voltage_drop", id="drop-equals-supply"),
    pytest.param(setv("driver", "voltage_drop", [2.0, 2.0, 2.0, 25.0]),
                 r"driver\.voltage_drop: must be below", "driver.voltage_drop",
                 id="drop-above-supply"),
    pytest.param(several(setv("cables", "t_min", 5.0), setv("cables", "t_max", 5.0)),
                 r"cables\.t_max: must be above cables\.t_min", "cables.t_max",
                 id="t-max-equals-t-min"),
    pytest.param(several(setv("cables", "t_min", 2.0), setv("cables", "t_max", [80, 80, 80, 1])),
                 r"cables\.t_max: must be above cables\.t_min", "cables.t_max",
                 id="t-max-below-t-min"),
    pytest.param(setv("cables", "t_min", 100.0), r"cables\.t_max: must be above cables\.t_min",
                 "cables.t_max", id="derived-t-max-below-t-min"),
]


@pytest.mark.parametrize(("edit", "match", "field"), BAD_RIGS)
def test_bad_rig_file(tmp_path, edit, match, field):
    data = copy.deepcopy(preset_dict())
    edit(data)
    path = write_rig(tmp_path, data)
    with pytest.raises(RigError, match=match) as info:
        load_rig(path)
    assert info.value.field == field
    assert isinstance(info.value, InputError) and isinstance(info.value, ValueError)


@pytest.mark.parametrize(("edit", "match", "field"), BAD_RIGS[:6])
def test_bad_rig_dict(edit, match, field):
    """The same checks without a file (rig_from_dict on the parsed dict)."""
    data = copy.deepcopy(preset_dict())
    edit(data)
    with pytest.raises(RigError, match=match):
        rig_from_dict(data)


def test_not_a_table():
    with pytest.raises(RigError, match="expected a table of sections"):
        rig_from_dict([1, 2, 3])  # type: ignore[arg-type]


BAD_FILES = [
    pytest.param("a = ", r"is not valid TOML", id="malformed-toml"),
    pytest.param("[frame\nwidth = 0.6\n", r"is not valid TOML", id="unclosed-table"),
    pytest.param(preset_text().replace("[motor]", "[frame]"), r"is not valid TOML",
                 id="duplicate-section"),
    pytest.param("", r"missing section \[frame\]", id="empty-file"),
]


@pytest.mark.parametrize(("text", "match"), BAD_FILES)
def test_bad_rig_text(tmp_path, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(RigError, match=match):
        load_rig(path)


def test_edited_text_keeps_other_values(tmp_path):
    """Editing the text of the preset (not the dict) reaches the same checks."""
    text = preset_text().replace("mass = 0.1 ", "mass = -0.1 ")
    path = tmp_path / "neg.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(RigError, match=r"platform\.mass: must be positive, got -0\.1 kg"):
        load_rig(path)


def test_missing_file(tmp_path):
    missing = tmp_path / "nope.toml"
    with pytest.raises(RigError, match=r"rig file '.*nope\.toml' not found"):
        load_rig(missing)
    with pytest.raises(RigError, match=r"rig file '.*nope\.toml' not found"):
        load_rig(str(missing))


def test_unknown_preset():
    with pytest.raises(RigError, match=r"rig 'nosuch': no such preset \(presets: .*paper"):
        load_rig("nosuch")


def test_unreadable_file(tmp_path):
    path = tmp_path / "binary.toml"
    path.write_bytes(b"\xff\xfe\x00name")
    with pytest.raises(RigError, match="cannot be read"):
        load_rig(path)


# --------------------------------------------------------------------------------------------
# the cable's fields, and the building-scale presets
# --------------------------------------------------------------------------------------------


def test_cable_fields_default_to_the_straight_massless_cable():
    rig = load_rig("paper")
    assert rig.cable_model == ("straight",) * 4 and not rig.sagging
    np.testing.assert_array_equal(rig.mass_per_length, 0.0)
    np.testing.assert_array_equal(rig.cable_weight, 0.0)
    # no safety factor: the statics bound tensions by t_max alone
    np.testing.assert_array_equal(rig.tension_limit, rig.t_max)
    assert np.all(np.isinf(rig.working_load))
    # left out of the file, so not written back
    text = rig_to_toml(rig)
    assert "\nmodel =" not in text and "\nmass_per_length =" not in text


@pytest.mark.parametrize("name", ["facade", "facade-8"])
def test_facade_presets(name):
    rig = load_rig(name)
    assert rig.sagging and rig.n == (4 if name == "facade" else 8)
    # every value of the preset carries its source or reasoning
    for sec, fields in SCHEMA.items():
        for key in fields:
            if f"{sec}.{key}" not in rig.defaulted and not (key == "t_max"
                                                             and not rig.t_max_given):
                assert rig.notes.get(f"{sec}.{key}"), f"{name}: {sec}.{key} has no note"
    # the rope's design factor of 10 bounds the tension below the winch's limit
    np.testing.assert_allclose(rig.working_load, rig.breaking_load / 10.0)
    np.testing.assert_allclose(rig.tension_limit, rig.working_load)
    assert np.all(rig.t_max > rig.working_load)
    # the rope weighs what its file says, per metre
    np.testing.assert_allclose(rig.cable_weight, rig.mass_per_length * 9.81)
    text = rig_to_toml(rig)
    from cablescaffold.model.rig import _comments

    again = rig_from_dict(tomllib.loads(text), notes=_comments(text))
    for f in ("anchors", "attachments", "stiffness", "mass_per_length", "cable_model",
              "breaking_load", "safety_factor", "diameter", "t_min", "wind_area"):
        a, b = getattr(rig, f), getattr(again, f)
        assert (a == b) if isinstance(a, tuple | float) else np.array_equal(a, b), f
    assert again.notes == rig.notes


def test_ea_is_another_name_of_stiffness():
    d = preset_dict()
    d["cables"]["EA"] = d["cables"].pop("stiffness")
    rig = rig_from_dict(d)
    np.testing.assert_array_equal(rig.stiffness, load_rig("paper").stiffness)
    d["cables"]["stiffness"] = 1000.0
    with pytest.raises(RigError, match="cables.EA: give the axial stiffness once"):
        rig_from_dict(d)


@pytest.mark.parametrize("key, value, match", [
    ("model", "rope", "cables.model"),
    ("model", ["straight", "catenary"], "cables.model has 2 values"),
    ("mass_per_length", -0.1, "cables.mass_per_length"),
    ("safety_factor", 0.5, "cables.safety_factor"),
    ("diameter", "thick", "cables.diameter"),
])
def test_bad_cable_fields(key, value, match):
    d = preset_dict()
    d["cables"][key] = value
    with pytest.raises(RigError, match=match):
        rig_from_dict(d)


def test_catenary_per_cable_and_the_safety_factor():
    d = preset_dict()
    d["cables"]["model"] = ["catenary", "catenary", "straight", "straight"]
    d["cables"]["mass_per_length"] = 0.01
    d["cables"]["safety_factor"] = 5.0
    rig = rig_from_dict(d)
    assert rig.sagging and rig.cable_codes.tolist() == [1, 1, 0, 0]
    np.testing.assert_allclose(rig.cable_weight, [0.0981, 0.0981, 0.0, 0.0])
    # breaking load 200 N over 5: 40 N, below the 80 N of the motors
    np.testing.assert_allclose(rig.tension_limit, 40.0)

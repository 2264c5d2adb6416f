"""Errors about the dicts of settings (robust=, refine=, pixels=) name the dict and the key the
caller wrote, whichever layer finds the fault: the bindings' reader (crates/handeye-py/src/settings.rs)
or the core's own check of its options, whose field names the bindings rename to the keys.
The defaults such messages quote are the defaults the key descriptions show."""

from __future__ import annotations

import re
from pathlib import Path

import handeye
import pytest
from handeye import _core
from handeye.vision import simulate
from rigs import make_rig

ROOT = Path(__file__).resolve().parent.parent
KEYS = {"robust": handeye.ROBUST_KEYS, "refine": handeye.REFINE_KEYS, "pixels": handeye.PIXEL_KEYS}


def located_keys(argument: str, name: str) -> list:
    """The keys of `name["key"]` locations (one, or several joined by ", "), or a failure."""
    parts = argument.split(", ")
    found = [re.fullmatch(rf'{name}\["(\w+)"\]', p) for p in parts]
    assert all(found), f"{argument!r} is not {name}[\"key\"]"
    return [m.group(1) for m in found]


def assert_names(error, name: str, key: str):
    keys = located_keys(error.value.argument, name)
    assert keys[0] == key, (error.value.argument, key)
    assert set(keys) <= set(KEYS[name]), keys
    assert str(error.value).startswith(error.value.argument + ":"), str(error.value)


@pytest.fixture(scope="module")
def rig():
    return make_rig(3, 12, "eye_in_hand", noisy=True)


@pytest.fixture(scope="module")
def views():
    return simulate.board_views(2, "eye_in_hand", 6)


ROBUST_CASES = [
    # the bindings' reader
    ({"min_angle_deg": "ten"}, "min_angle_deg"),
    ({"pairs": True}, "pairs"),
    ({"max_pairs": -1}, "max_pairs"),
    ({"ransac": "yes"}, "ransac"),
    ({"seed": -1}, "seed"),
    ({"rotation_threshold_deg": -1}, "rotation_threshold_deg"),
    ({"translation_threshold_mm": 0}, "translation_threshold_mm"),
    ({"refit": 3}, "refit"),
    # the core's checks, renamed
    ({"min_angle_deg": 100, "max_angle_deg": 50}, "min_angle_deg"),
    ({"max_angle_deg": 200}, "min_angle_deg"),
    ({"pairs": 0}, "pairs"),
    ({"pairs": 1.5}, "pairs"),
    ({"probability": 1.0}, "probability"),
    ({"outlier_rate": 1.0}, "outlier_rate"),
    ({"max_samples": 0}, "max_samples"),
    ({"exhaustive_frames": 10**6}, "exhaustive_frames"),
    ({"max_motions": 0}, "max_motions"),
    ({"refit": "all"}, "refit"),
]


@pytest.mark.parametrize("settings, key", ROBUST_CASES)
def test_robust_errors_name_the_key(rig, settings, key):
    with pytest.raises(handeye.InvalidInputError) as e:
        handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=rig.setup, robust=settings)
    assert_names(e, "robust", key)


REFINE_CASES = [
    ({"loss": "l1"}, "loss"),
    ({"loss": 3}, "loss"),
    ({"loss_scale": "wide"}, "loss_scale"),
    ({"loss_scale": 0.01}, "loss_scale"),  # the core's range check
    ({"camera_noise_deg_mm": (0, 1)}, "camera_noise_deg_mm"),
    ({"camera_noise_deg_mm": "0.1, 1"}, "camera_noise_deg_mm"),
    ({"robot_noise_deg_mm": (-1, 1)}, "robot_noise_deg_mm"),
    ({"robot_noise_deg_mm": (0.1, "one")}, "robot_noise_deg_mm"),
    ({"max_iterations": 0}, "max_iterations"),
    ({"max_iterations": True}, "max_iterations"),
]


@pytest.mark.parametrize("settings, key", REFINE_CASES)
def test_refine_errors_name_the_key(rig, settings, key):
    with pytest.raises(handeye.InvalidInputError) as e:
        handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=rig.setup, refine=settings)
    assert_names(e, "refine", key)


PIXEL_CASES = [
    ({"intrinsics": "sometimes"}, "intrinsics"),
    ({"intrinsics": 3}, "intrinsics"),
    ({"pixel_noise_px": "x"}, "pixel_noise_px"),
    ({"pixel_noise_px": True}, "pixel_noise_px"),
    ({"pixel_noise_px": -1}, "pixel_noise_px"),  # the core's check, renamed
    ({"robot_noise_deg_mm": (0, 1)}, "robot_noise_deg_mm"),
    ({"robot_noise_deg_mm": "ab"}, "robot_noise_deg_mm"),
    ({"robot_noise_deg_mm": (0.1, None)}, "robot_noise_deg_mm"),
    ({"loss": "l1"}, "loss"),
    ({"loss_scale": "x"}, "loss_scale"),
    ({"loss_scale": -1}, "loss_scale"),  # the core's check
    ({"reject_quantile": 2}, "reject_quantile"),  # the core's check
    ({"reject_quantile": [0.9]}, "reject_quantile"),
    ({"max_iterations": 0}, "max_iterations"),
    ({"detector_bias_px": -0.1}, "detector_bias_px"),  # the core's check, renamed
    ({"detector_bias_px": "x"}, "detector_bias_px"),
]


@pytest.mark.parametrize("settings, key", PIXEL_CASES)
def test_pixel_errors_name_the_key(views, settings, key):
    v = views
    with pytest.raises(handeye.InvalidInputError) as e:
        _core.calibrate_pixels(v.robot_poses, v.camera_poses(), v.object_points, v.image_points, v.intrinsics.K,
                               v.intrinsics.dist, setup=v.setup, pixels=settings)
    assert_names(e, "pixels", key)


@pytest.mark.parametrize("name", ["robust", "refine", "pixels"])
def test_unknown_keys_and_wrong_types_name_the_dict(rig, views, name):
    def call(value):
        if name == "pixels":
            v = views
            return _core.calibrate_pixels(v.robot_poses, v.camera_poses(), v.object_points, v.image_points,
                                          v.intrinsics.K, v.intrinsics.dist, setup=v.setup, pixels=value)
        return handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=rig.setup, **{name: value})

    for value, said in [({"bad key": 1}, "unknown key"), ({3: 1}, "not a string"), ("huber", "a dict")]:
        with pytest.raises(handeye.InvalidInputError, match=said) as e:
            call(value)
        assert e.value.argument == name
    with pytest.raises(handeye.InvalidInputError) as e:
        call({"bad key": 1})
    # The remedy lists the accepted keys, every one of them.
    assert all(k in str(e.value) for k in KEYS[name])


@pytest.mark.parametrize("settings, key", [({"max_samples": 0}, "max_samples"), ({"max_motions": 0}, "max_motions")])
def test_the_defaults_a_message_quotes_are_the_keys_defaults(rig, settings, key):
    with pytest.raises(handeye.InvalidInputError) as e:
        handeye.calibrate(rig.robot_poses, rig.camera_poses, setup=rig.setup, robust=settings)
    quoted = re.search(r"the default is (\d+)", str(e.value))
    assert quoted, str(e.value)
    assert re.search(rf"\({quoted.group(1)}\)$", handeye.ROBUST_KEYS[key]), (quoted.group(1), handeye.ROBUST_KEYS[key])


# --- the sources: the core names its own fields; the bindings map every one to a key ------------

CORE_CHECKS = {
    # dict -> (core file, the blocks holding the option checks), binding file with CORE_NAMES
    "robust": ("crates/handeye/src/robust/pipeline.rs", ["impl std::str::FromStr for Refit", "impl RobustOptions"],
               "crates/handeye-py/src/robust.rs"),
    "refine": ("crates/handeye/src/refine/mod.rs", ["impl RefineOptions"], "crates/handeye-py/src/refine.rs"),
    "pixels": ("crates/handeye/src/refine/reprojection/mod.rs", ["impl PixelOptions"],
               "crates/handeye-py/src/pixels.rs"),
}
#: Core fields the Python dict cannot set, so no error can name them to a Python caller.
NOT_SETTABLE = {"refine": {"tolerance"}}


def block(text: str, head: str) -> str:
    """The text of the `head { ... }` block (braces counted)."""
    start = text.index(head)
    depth, i = 0, text.index("{", start)
    for j in range(i, len(text)):
        depth += {"{": 1, "}": -1}.get(text[j], 0)
        if depth == 0:
            return text[i:j]
    raise AssertionError(f"unclosed block {head}")


def core_fields(path: str, heads) -> set:
    text = (ROOT / path).read_text()
    fields = set()
    for head in heads:
        body = block(text, head)
        for loc in re.findall(r'Location::whole\("([^"]+)"\)', body):
            fields.update(loc.split(", "))
        # names checked in a loop: for (name, value) in [("field", o.field), ...]
        fields.update(re.findall(r'\(\s*"([a-z_.]+)",\s*(?:self|o)\.', body))
    return fields


def binding_names(path: str) -> dict:
    text = (ROOT / path).read_text()
    start = text.index("const CORE_NAMES")
    table = text[start:text.index("];", start)]
    return dict(re.findall(r'\("([a-z_., ]+)",\s*"(\w+)"\)', table))


@pytest.mark.parametrize("name", sorted(CORE_CHECKS))
def test_every_field_the_core_names_maps_to_an_accepted_key(name):
    core, heads, binding = CORE_CHECKS[name]
    fields = core_fields(core, heads)
    names = binding_names(binding)
    assert len(fields) >= 5 and len(names) >= 5, (fields, names)  # the parsing found the checks
    assert set(names.values()) <= set(KEYS[name]), set(names.values()) - set(KEYS[name])
    unmapped = fields - set(names) - NOT_SETTABLE.get(name, set())
    assert not unmapped, f"{core} names {sorted(unmapped)}, which {binding}'s CORE_NAMES does not map"


def test_the_core_names_no_python_dict_key():
    """The core is language-neutral: `robust["key"]`-style names belong to the bindings."""
    found = []
    for path in sorted((ROOT / "crates/handeye/src").rglob("*.rs")):
        for n, line in enumerate(path.read_text().splitlines(), 1):
            if re.search(r'\b(robust|refine|pixels)\[\\"', line):
                found.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()}")
    assert not found, "\n".join(found)


@pytest.mark.parametrize("ready", [(0.1, -1), (0, 1.0), (float("nan"), 1.0)])
def test_the_calibrators_ready_sigma_is_named_as_written(ready):
    # The core checks its fields ready_rotation and ready_translation; the caller wrote one pair.
    with pytest.raises(handeye.InvalidInputError, match=r"^ready_sigma_deg_mm: must be two positive numbers") as e:
        handeye.Calibrator(setup="eye_in_hand", ready_sigma_deg_mm=ready)
    assert e.value.argument == "ready_sigma_deg_mm"

"""Fuzz the stereo inputs through the CLI: PNG images, rig JSON and rig YAML."""

from __future__ import annotations

import json
import shutil

from hypothesis import given
from hypothesis import strategies as st

from .conftest import (
    DATASETS,
    FUZZ,
    ROOT,
    TOKENS,
    apply_ops,
    apply_token_edits,
    check_run_folder,
    fresh,
    mutation_ops,
    pipeline,
    run_cli,
    token_edits,
)

PAIR = DATASETS / "pcl_stereo"
RIG_YAML = ROOT / "configs/devices/stereo_rig.yaml"


def _steps(rig: str, rectify: bool) -> str:
    return (
        f"  - op: read_stereo\n    left: stereo_left.png\n    right: stereo_right.png\n"
        f"    rig: {rig}\n    rectify: {str(rectify).lower()}\n"
        "  - op: export_image\n    image: left\n"
    )


def _run(tmp_path, replace: dict[str, bytes], rig: str = "rig.json", rectify: bool = False):
    work, inp, out = fresh(tmp_path)
    for name in ("stereo_left.png", "stereo_right.png", "rig.json"):
        shutil.copy(PAIR / name, inp / name)
    (inp / "rig.yaml").write_bytes(_rig_yaml_640())
    for name, data in replace.items():
        (inp / name).write_bytes(data)
    pipe = pipeline(work, "st", _steps(rig, rectify), inp)
    # a YAML rig config reports every problem, one line each; the other files one line
    one_line = rig != "rig.yaml"
    r = run_cli(["run", str(pipe), "--out", str(out)], work, out, one_line=one_line)
    result = check_run_folder(r)
    if result is not None:
        assert (out / "left.png").stat().st_size > 0 or any(out.glob("*.png"))
        assert result["stereo"]["image_size"] == [640, 480]
    return r


def _rig_yaml_640() -> bytes:
    return RIG_YAML.read_bytes()


@FUZZ
@given(which=st.sampled_from(["stereo_left.png", "stereo_right.png"]), ops=mutation_ops(),
       keep_signature=st.booleans())  # fmt: skip
def test_png_bytes(tmp_path, which, ops, keep_signature):
    data = (PAIR / which).read_bytes()
    _run(tmp_path, {which: apply_ops(data, ops, 8 if keep_signature else 0)})


_RIG = json.loads((PAIR / "rig.json").read_text())
_VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**12), 10**12),
    st.none(),
    st.text(max_size=5),
    st.lists(st.floats(-1e3, 1e3), max_size=5),
    st.lists(st.lists(st.floats(-1e3, 1e3), max_size=4), max_size=4),
)


@FUZZ
@given(key=st.sampled_from(sorted(_RIG)), value=_VALUES, rectify=st.booleans())
def test_rig_json_values(tmp_path, key, value, rectify):
    rig = dict(_RIG)
    rig[key] = value
    text = json.dumps(rig, allow_nan=True).encode()
    _run(tmp_path, {"rig.json": text}, rectify=rectify)


@FUZZ
@given(ops=mutation_ops())
def test_rig_json_bytes(tmp_path, ops):
    _run(tmp_path, {"rig.json": apply_ops((PAIR / "rig.json").read_bytes(), ops)})


@FUZZ
@given(edits=token_edits(), ops=st.one_of(st.none(), mutation_ops(2)), rectify=st.booleans())
def test_rig_yaml(tmp_path, edits, ops, rectify):
    data = apply_token_edits(_rig_yaml_640(), edits, first_line=9)
    if ops is not None:
        data = apply_ops(data, ops)
    _run(tmp_path, {"rig.yaml": data}, rig="rig.yaml", rectify=rectify)


def test_unmutated_pair_runs(tmp_path):
    assert _run(tmp_path, {}).code == 0
    assert _run(tmp_path, {}, rectify=True).code == 0
    assert _run(tmp_path, {}, rig="rig.yaml").code in (0, 2)


assert TOKENS  # shared with the other fuzz tests

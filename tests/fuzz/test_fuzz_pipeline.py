"""Fuzz pipeline YAML (text and values) and ``--set`` through ``pointshape run``."""

from __future__ import annotations

import yaml
from hypothesis import given
from hypothesis import strategies as st

from .conftest import (
    DATASETS,
    DEVICE,
    FUZZ,
    TOKENS,
    apply_ops,
    apply_token_edits,
    check_run_folder,
    fresh,
    mutation_ops,
    run_cli,
    token_edits,
)

RECORDING = DATASETS / "wine_bottle/recording.txt"
BASE = f"""name: fuzz
input: {RECORDING}
seed: 0
steps:
  - op: read_tracker
    device: {DEVICE}
    units: cm
    sample_rate_hz: 15
    output: points
  - op: filter_outliers
    cloud: points
    method: statistical
    nb_neighbors: 20
    std_ratio: 3.0
  - id: exp
    op: export_cloud
    cloud: points
    name: trace
    formats: [xyz]
"""

_VALUES = st.one_of(
    st.sampled_from([t.decode("utf-8", "replace") for t in TOKENS]),
    st.integers(-(10**12), 10**12),
    st.floats(allow_nan=True, allow_infinity=True),
    st.none(),
    st.booleans(),
    st.lists(st.integers(-3, 3), max_size=4),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
    st.sampled_from(["../x", "/tmp/x", "..", ".", "a/b", "", "x" * 300, "points", "radius"]),
)


def _run(tmp_path, text: bytes | str, *extra: str):
    work, inp, out = fresh(tmp_path)
    pipe = work / "p.yaml"
    pipe.write_bytes(text if isinstance(text, bytes) else text.encode())
    r = run_cli(["run", str(pipe), "--out", str(out), *extra], work, out, one_line=False)
    check_run_folder(r)
    return r


@FUZZ
@given(ops=mutation_ops())
def test_pipeline_bytes(tmp_path, ops):
    _run(tmp_path, apply_ops(BASE.encode(), ops))


@FUZZ
@given(edits=token_edits())
def test_pipeline_tokens(tmp_path, edits):
    _run(tmp_path, apply_token_edits(BASE.encode(), edits, first_line=1))


@FUZZ
@given(step=st.integers(0, 2), key=st.sampled_from(
    ["output", "cloud", "name", "method", "nb_neighbors", "std_ratio", "radius", "nb_points",
     "units", "sample_rate_hz", "formats", "format", "on_error", "sensor_offset_m", "id", "op",
     "device", "extra"]), value=_VALUES)  # fmt: skip
def test_pipeline_values(tmp_path, step, key, value):
    data = yaml.safe_load(BASE)
    data["steps"][step][key] = value
    _run(tmp_path, yaml.safe_dump(data, allow_unicode=True))


@FUZZ
@given(key=st.sampled_from(["seed", "name", "input", "exp.name", "exp.cloud", "steps.1.radius",
                            "filter_outliers.std_ratio", "read_tracker.units", "nope.x", "steps.9",
                            "steps.x.y", "exp.formats.0", "", "="]),
       value=st.sampled_from(["1", "-1", "nan", "1e309", "[1, 2", "{a: 1}", "../x", "", "ply",
                              "!!python/object:os.system", "*a", "&a x"]))  # fmt: skip
def test_set_overrides(tmp_path, key, value):
    _run(tmp_path, BASE, "--set", f"{key}={value}")


def test_unmutated_pipeline_runs(tmp_path):
    r = _run(tmp_path, BASE)
    assert r.code == 0 and (r.out / "trace.xyz").exists()

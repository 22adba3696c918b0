import textwrap

import pytest

from pointshape.errors import ConfigError
from pointshape.io.yamlio import load_yaml
from pointshape.pipeline import apply_override, load_pipeline


def _write(tmp_path, text):
    p = tmp_path / "p.yaml"
    p.write_text(textwrap.dedent(text))
    return p


def test_valid_pipeline_loads(tmp_path):
    p = _write(
        tmp_path,
        """\
        name: demo
        steps:
          - op: filter_outliers
            std_ratio: 3.0
          - op: export_cloud
            formats: [ply]
        """,
    )
    pipe = load_pipeline(p)
    assert [s.op for s in pipe.steps] == ["filter_outliers", "export_cloud"]
    assert pipe.steps[0].std_ratio == 3.0


def test_all_errors_at_once_with_file_line_and_key(tmp_path):
    p = _write(
        tmp_path,
        """\
        name: demo
        steps:
          - op: filter_outliers
            std_ratio: -1
            colour: red
          - op: no_such_step
          - op: export_cloud
            formats: [ply, stl]
        """,
    )
    with pytest.raises(ConfigError) as info:
        load_pipeline(p)
    problems = info.value.problems
    text = "\n".join(problems)
    assert f"{p}:4: steps.0.std_ratio: Input should be greater than 0 (got -1)" in text
    assert f"{p}:5: steps.0.colour: unknown key" in text
    assert f"{p}:6: steps.1:" in text and "'no_such_step'" in text
    assert f"{p}:8: steps.2.formats.1:" in text and "'stl'" in text
    assert len(problems) == 4


def test_wrong_type_and_missing_steps(tmp_path):
    p = _write(
        tmp_path,
        """\
        name: demo
        steps:
          - op: filter_outliers
            nb_neighbors: many
        """,
    )
    with pytest.raises(ConfigError, match=r"p.yaml:4: steps.0.nb_neighbors: .*integer"):
        load_pipeline(p)
    p = _write(tmp_path, "name: demo\n")
    with pytest.raises(ConfigError, match=r"steps: Field required"):
        load_pipeline(p)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("name: [unclosed\n", r"p.yaml:\d+: invalid YAML"),
        ("", "empty YAML document"),
        ("- just\n- a list\n", "expected a mapping"),
        ("name: a\nname: b\nsteps: []\n", r"p.yaml:2: duplicate key 'name'"),
        ("name: a\nsteps: !!python/object:os.system ls\n", "invalid YAML"),
        ("name: a\nsteps:\n  - op: filter_outliers\n    [a]: 1\n", r"p.yaml:4: invalid YAML"),
        ("? {a: 1}\n: 2\n", r"p.yaml:1: invalid YAML"),
    ],
)
def test_bad_yaml(tmp_path, text, message):
    with pytest.raises(ConfigError, match=message):
        load_pipeline(_write(tmp_path, text))


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="file not found"):
        load_pipeline(tmp_path / "nope.yaml")


def test_overrides_by_op_id_and_index(tmp_path):
    data = {"name": "d", "steps": [{"op": "filter_outliers"}, {"op": "export_cloud", "id": "out"}]}
    assert apply_override(data, "filter_outliers.std_ratio=3")["steps"][0]["std_ratio"] == 3
    assert apply_override(data, "out.formats=[pcd]")["steps"][1]["formats"] == ["pcd"]
    assert apply_override(data, "steps.0.method=radius")["steps"][0]["method"] == "radius"
    assert apply_override(data, "seed=7")["seed"] == 7
    assert "std_ratio" not in data["steps"][0], "override must not mutate its input"
    with pytest.raises(ConfigError, match="no top-level key or step named 'render'"):
        apply_override(data, "render.width=3")
    with pytest.raises(ConfigError, match="expected key.path=value"):
        apply_override(data, "seed")


def test_override_then_validation_error(tmp_path):
    p = _write(tmp_path, "name: demo\nsteps:\n  - op: filter_outliers\n")
    with pytest.raises(ConfigError, match=r"steps.0.std_ratio: Input should be greater than 0"):
        load_pipeline(p, ["filter_outliers.std_ratio=-2"])
    assert load_pipeline(p, ["filter_outliers.std_ratio=2.5"]).steps[0].std_ratio == 2.5


def test_ambiguous_op_needs_id(tmp_path):
    data = {"name": "d", "steps": [{"op": "export_cloud"}, {"op": "export_cloud"}]}
    with pytest.raises(ConfigError, match="2 steps have op 'export_cloud'"):
        apply_override(data, "export_cloud.formats=[ply]")


def test_yaml_line_map(tmp_path):
    p = _write(tmp_path, "name: a\nsteps:\n  - op: x\n    k: 1\n")
    data, lines = load_yaml(p)
    assert data["steps"][0]["k"] == 1
    assert lines[("steps", 0, "k")] == 4 and lines[("steps", 0)] == 3


@pytest.mark.parametrize(
    ("offset", "message"),
    [("[0, 0, 6]", "6.000 m is not a few mm"), ("[0, 0, .nan]", "expected 3 finite numbers")],
)
def test_read_tracker_offset_checked_like_the_device_file(tmp_path, offset, message):
    head = "name: demo\nsteps:\n  - op: read_tracker\n"
    p = _write(tmp_path, f"{head}    sensor_offset_m: {offset}\n")
    with pytest.raises(ConfigError, match=rf"p.yaml:4: steps.0.sensor_offset_m: .*{message}"):
        load_pipeline(p)
    p = _write(tmp_path, f"{head}    sensor_offset_m: [0.0, 0.0, 0.006]\n")
    assert load_pipeline(p).steps[0].sensor_offset_m == [0.0, 0.0, 0.006]

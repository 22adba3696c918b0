"""Fuzz the point-cloud readers through the CLI: PLY (ascii, binary), PCD in all three encodings."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from pointshape.cloud import to_cloud

from .conftest import (
    CLOUD_STEPS,
    DATASETS,
    EXAMPLES,
    FUZZ,
    TOKENS,
    apply_ops,
    check_run_folder,
    fresh,
    header_edit,
    mutation_ops,
    pipeline,
    run_cli,
    run_cli_subprocess,
)


def _seeds(tmp) -> dict[str, bytes]:
    import open3d as o3d

    pts = np.random.default_rng(0).normal(size=(300, 3)) * 0.05
    pcd = to_cloud(pts)
    out = {}
    for name, ascii_ in (("binary.ply", False), ("ascii.ply", True), ("binary.pcd", False),
                         ("ascii.pcd", True)):  # fmt: skip
        path = tmp / name
        o3d.t.io.write_point_cloud(str(path), pcd, write_ascii=ascii_)
        out[name] = path.read_bytes()
    out["compressed.pcd"] = (DATASETS / "pcl/noisy_slice_displaced.pcd").read_bytes()
    return out


_SEEDS: dict[str, bytes] = {}


def _seed(name, tmp):
    if not _SEEDS:
        _SEEDS.update(_seeds(tmp))
    return _SEEDS[name]


def _header_len(data: bytes) -> int:
    for marker in (b"end_header\n", b"\nDATA ascii\n", b"\nDATA binary\n",
                   b"\nDATA binary_compressed\n"):  # fmt: skip
        i = data.find(marker)
        if i >= 0:
            return i + len(marker)
    return 0


def _run(tmp_path, name: str, data: bytes, subprocess: bool = False):
    work, inp, out = fresh(tmp_path)
    path = inp / name
    path.write_bytes(data)
    pipe = pipeline(work, "cld", CLOUD_STEPS, path)
    argv = ["run", str(pipe), "--out", str(out)]
    r = (run_cli_subprocess if subprocess else run_cli)(argv, work, out)
    if check_run_folder(r) is not None:
        assert (out / "points.ply").stat().st_size > 0
    return r


NAMES = ["binary.ply", "ascii.ply", "binary.pcd", "ascii.pcd", "compressed.pcd"]
PCD_KEYS = [b"FIELDS", b"SIZE", b"TYPE", b"COUNT", b"WIDTH", b"HEIGHT", b"POINTS", b"DATA"]


@FUZZ
@given(name=st.sampled_from(NAMES), ops=mutation_ops(), in_body=st.booleans())
def test_cloud_bytes(tmp_path, name, ops, in_body):
    seed = _seed(name, tmp_path)
    _run(tmp_path, name, apply_ops(seed, ops, _header_len(seed) if in_body else 0))


_WORDS = [b"F", b"I", b"U", b"X", b"1", b"2", b"4", b"8", b"x", b"y", b"z", b"rgb", b"ascii",
          b"binary", b"binary_compressed"]  # fmt: skip


@st.composite
def header_values(draw):
    n = draw(st.integers(1, 4))
    word = st.one_of(
        st.sampled_from(TOKENS[:20]),
        st.integers(-5, 10**9).map(lambda i: str(i).encode()),
        st.sampled_from(_WORDS),
    )
    return b" ".join(draw(word) for _ in range(n))


@FUZZ
@given(name=st.sampled_from(["binary.pcd", "ascii.pcd", "compressed.pcd"]),
       key=st.sampled_from(PCD_KEYS), value=header_values())  # fmt: skip
def test_pcd_header(tmp_path, name, key, value):
    _run(tmp_path, name, header_edit(_seed(name, tmp_path), key, value))


@FUZZ
@given(
    name=st.sampled_from(["binary.ply", "ascii.ply"]),
    value=st.one_of(st.integers(-3, 10**10).map(lambda i: str(i).encode()), header_values()),
)
def test_ply_vertex_count(tmp_path, name, value):
    _run(tmp_path, name, header_edit(_seed(name, tmp_path), b"element vertex", value))


@pytest.mark.parametrize("i", range(max(2, EXAMPLES // 2)))
def test_compressed_pcd_in_a_child_process(tmp_path, i):
    """A few through a child process: a segfault shows as a signal, not a dead test run."""
    rng = np.random.default_rng(i)
    seed = _seed("compressed.pcd", tmp_path)
    key = PCD_KEYS[int(rng.integers(len(PCD_KEYS)))]
    value = str(int(rng.integers(0, 10**8))).encode()
    _run(tmp_path, "compressed.pcd", header_edit(seed, key, value), subprocess=True)


def test_unmutated_seeds_run(tmp_path):
    for name in NAMES:
        assert _run(tmp_path, name, _seed(name, tmp_path)).code == 0, name

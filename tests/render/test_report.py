"""HTML reports: the run page (plotly 3-D view, offline) and the batch page, in a real browser."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from pointshape.render.report import (
    REPORT_FILES,
    batch_plots,
    batch_report_html,
    place_plotly_js,
    plotly_js_path,
    primitives_table,
    view_traces,
    write_batch_report,
    write_run_report,
)

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")

CYLINDER = {
    "type": "cylinder",
    "center": [0.4, 0.0, 0.06],
    "axis": [0.0, 0.0, 1.0],
    "radius": 0.033,
    "height": 0.115,
    "posterior": {"sphere": 0.01, "cylinder": 0.98, "plane": 0.01},
    "n_points": 1500,
}


def _cylinder_points(n: int = 3000, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = rng.uniform(0, 2 * np.pi, n)
    z = rng.uniform(0.0, 0.115, n)
    return np.column_stack([0.4 + 0.033 * np.cos(t), 0.033 * np.sin(t), z])


@pytest.fixture()
def fusion_run(tmp_path) -> Path:
    """A run folder as the fusion pipeline writes one: points, a primitive, a fused mesh."""
    import open3d as o3d

    from pointshape.cloud import to_cloud
    from pointshape.io.clouds import write_cloud

    folder = tmp_path / "run"
    folder.mkdir()
    pts = _cylinder_points()
    write_cloud(folder / "points.ply", to_cloud(pts, label=np.zeros(len(pts), dtype=np.int32)))
    prim = o3d.geometry.TriangleMesh.create_cylinder(radius=0.033, height=0.115)
    prim.translate([0.4, 0.0, 0.0575])
    o3d.io.write_triangle_mesh(str(folder / "primitive_0_cylinder.ply"), prim)
    fused = o3d.geometry.TriangleMesh.create_sphere(radius=0.04, resolution=12)
    fused.translate([0.4, 0.0, 0.06])
    o3d.io.write_triangle_mesh(str(folder / "fused_mesh.ply"), fused)
    result = {
        "input": "/data/session/recording.txt",
        "n_points": len(pts),
        "n_outliers": 12,
        "primitives": [CYLINDER],
        "fusion": {
            "voxel_size_m": 0.004,
            "roi_min": [0.3, -0.1, 0.0],
            "roi_max": [0.5, 0.1, 0.2],
            "fused": {"n_observed": 5000, "n_occupied": 800},
            "seconds": 0.5,
        },
    }
    manifest = {
        "pipeline": "/p/fusion.yaml",
        "name": "fusion",
        "command": ["pointshape", "run", "/p/fusion.yaml"],
        "started_utc": "2026-12-14T20:00:00+00:00",
        "resolved_input": "/data/session/recording.txt",
        "versions": {"python": "3.11"},
        "step_seconds": {"0:read_tracker": 0.2},
        "total_seconds": 0.2,
        "inputs_sha256": {"/data/session/recording.txt": "ab" * 32},
        "outputs": ["result.json", "manifest.json"],
    }
    (folder / "result.json").write_text(json.dumps(result))
    (folder / "manifest.json").write_text(json.dumps(manifest))
    write_run_report(folder)
    return folder


class TestViewTraces:
    def test_one_trace_per_cloud_and_mesh(self):
        verts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
        traces = view_traces(
            {"points": _cylinder_points(10)}, {"m": (verts, [[0, 1, 2]], (1, 0, 0))}
        )
        assert [t["type"] for t in traces] == ["scatter3d", "mesh3d"]
        assert (
            len(traces[0]["x"]) == 10
            and traces[1]["i"] == [0]
            and traces[1]["color"] == "rgb(255,0,0)"
        )

    def test_large_clouds_are_thinned(self):
        traces = view_traces({"points": _cylinder_points(5000)}, max_points=1000)
        assert len(traces[0]["x"]) == 1000

    def test_other_clouds_start_hidden(self):
        traces = view_traces({"points": _cylinder_points(10), "stereo": _cylinder_points(10)})
        assert [t["visible"] for t in traces] == [True, "legendonly"]

    def test_only_the_fused_map_mesh_starts_shown(self):
        tri = (np.eye(3), [[0, 1, 2]], (0.5, 0.5, 0.5))
        traces = view_traces(None, {"fused_mesh": tri, "tactile_mesh": tri, "stereo_mesh": tri})
        assert [t["visible"] for t in traces] == [True, "legendonly", "legendonly"]

    def test_empty_cloud_and_mesh_are_left_out(self):
        assert (
            view_traces({"points": np.zeros((0, 3))}, {"m": (np.zeros((0, 3)), [], (0, 0, 0))})
            == []
        )


class TestRunReport:
    def test_page_and_plotly_beside_it(self, fusion_run):
        assert all((fusion_run / n).is_file() for n in REPORT_FILES)
        page = (fusion_run / "report.html").read_text()
        assert '<script src="plotly.min.js"></script>' in page
        assert "http://" not in page and "https://" not in page.split("<script>")[0]

    def test_plotly_is_linked_not_copied_where_the_file_system_allows(self, tmp_path):
        src = plotly_js_path()
        a = place_plotly_js(tmp_path / "a.js")
        assert a.read_bytes() == src.read_bytes()
        if a.stat().st_dev != src.stat().st_dev:
            pytest.skip("the temporary folder is on another file system than plotly")
        assert a.stat().st_ino == src.stat().st_ino  # one file on disk, not 4.8 MB more

    def test_plotly_is_copied_where_links_are_refused(self, tmp_path, monkeypatch):
        def refused(*args):
            raise OSError(18, "Invalid cross-device link")

        monkeypatch.setattr("pointshape.render.report.os.link", refused)
        a = place_plotly_js(tmp_path / "a.js")
        assert a.read_bytes() == plotly_js_path().read_bytes()
        assert a.stat().st_ino != plotly_js_path().stat().st_ino

    def test_fusion_mesh_and_section_are_in_the_page(self, fusion_run):
        page = (fusion_run / "report.html").read_text()
        assert '"name":"fused_mesh"' in page and "<h2>Fusion</h2>" in page
        assert "n_occupied 800" in page

    def test_primitives_table_in_mm(self):
        html = primitives_table([CYLINDER])
        assert "<td>cylinder</td>" in html and ">33<" in html and "cylinder 0.980" in html

    def test_written_by_every_pointshape_run(self, tmp_path, pipelines_dir, datasets):
        from pointshape.pipeline import load_pipeline, run_pipeline

        pipe = load_pipeline(pipelines_dir / "tactile_shape.yaml", ["read_tracker.units=cm"])
        pipe.steps[:] = [s for s in pipe.steps if s.op != "render"]
        report = run_pipeline(
            pipe, tmp_path / "out", datasets / "objects" / "can" / "recording.txt"
        )
        manifest = json.loads((report.out_dir / "manifest.json").read_text())
        assert set(REPORT_FILES) <= set(manifest["outputs"])
        page = (report.out_dir / "report.html").read_text()
        assert '"type":"scatter3d"' in page and "primitive_0_cylinder" in page


def _rows(n_ok: int = 3) -> list[dict]:
    rows = []
    for i in range(n_ok):
        rows.append(
            {
                "run": f"s{i}",
                "input": f"/d/s{i}/recording.txt",
                "status": "ok",
                "error": "",
                "seconds": 1.0 + i,
                "points": 1800,
                "outliers": 100 + i,
                "primitives": [{**CYLINDER, "radius": 0.033 + 0.001 * i}],
                "object": "can",
                "truth_matches": [
                    {
                        "type": "cylinder",
                        "truth_radius": 0.033,
                        "radius": 0.033 + 0.001 * i,
                        "radius_error": 0.001 * i,
                    }
                ],
            }
        )
    rows.append(
        {
            "run": "bad",
            "input": "/d/bad.txt",
            "status": "error",
            "error": "bad.txt: empty",
            "seconds": 0.01,
            "points": None,
            "outliers": None,
            "primitives": [],
        }
    )
    return rows


class TestBatchReport:
    def test_plots_of_radii_and_time(self):
        plots = batch_plots(_rows())
        assert set(plots) == {"radii", "time"}
        assert all(uri.startswith("data:image/png;base64,") for uri in plots.values())

    def test_no_truth_no_radius_plot(self):
        rows = [{**r, "truth_matches": []} for r in _rows()]
        assert set(batch_plots(rows)) == {"time"}

    def test_one_table_row_per_session_and_errors_shown(self, tmp_path):
        page = batch_report_html(tmp_path, _rows(), {"plots": {}})
        body = page.split("<tbody>")[1].split("</tbody>")[0]
        assert body.count("<tr") == 4 and "bad.txt: empty" in body
        assert 'class="sortable"' in page


# ------------------------------------------------------------------ in a real browser


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    """Headless Debian Chromium driven by Selenium, console messages recorded."""
    if not CHROMIUM.exists() or not CHROMEDRIVER.exists():
        pytest.skip(
            "Debian chromium and chromium-driver are not installed (make test installs them)"
        )
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = str(CHROMIUM)
    for flag in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--enable-unsafe-swiftshader",  # WebGL on the CPU (plotly's 3-D view)
        "--window-size=1200,1400",
        f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}",
    ):
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(options=opts, service=Service(str(CHROMEDRIVER)))
    driver.set_page_load_timeout(60)
    yield driver
    driver.quit()


def _open(driver, page: Path) -> None:
    driver.get_log("browser")  # drop earlier pages' messages
    driver.get(page.resolve().as_uri())


def _console_errors(driver) -> list[str]:
    return [e["message"] for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def _png(data: bytes) -> np.ndarray:
    return cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)


def _not_blank(img: np.ndarray) -> float:
    """Share of pixels that are not the page's white."""
    return float(np.mean(np.any(img < 235, axis=2)))


def _requests(driver) -> list[str]:
    return driver.execute_script(
        "return [location.href].concat(performance.getEntriesByType('resource')"
        ".map(function (e) { return e.name; }));"
    )


def test_run_report_in_chromium(browser, fusion_run):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    _open(browser, fusion_run / "report.html")
    WebDriverWait(browser, 30).until(
        lambda d: d.execute_script("return document.querySelectorAll('#view3d canvas').length")
    )
    assert not _console_errors(browser)
    assert all(u.startswith(("file:", "data:", "blob:")) for u in _requests(browser))
    tables = browser.find_elements(By.CSS_SELECTOR, "table.sortable tbody tr")
    assert len(tables) == 1 and "cylinder" in tables[0].text
    assert browser.execute_script("return document.getElementById('view3d').data.length") == 3
    view = browser.find_element(By.ID, "view3d")
    before = _png(view.screenshot_as_png)
    coloured = np.mean((before.max(axis=2).astype(int) - before.min(axis=2)) > 60)
    assert _not_blank(before) > 0.05 and coloured > 0.005  # points and meshes drawn
    browser.execute_script(
        "return Plotly.relayout('view3d', {'scene.camera.eye': {x: 0.1, y: 2.2, z: 0.4}});"
    )
    browser.execute_script("return new Promise(function (r) { setTimeout(r, 500); });")
    after = _png(view.screenshot_as_png)
    assert np.mean(np.any(np.abs(after.astype(int) - before) > 30, axis=2)) > 0.02  # it turned
    assert not _console_errors(browser)


def test_batch_report_in_chromium(browser, tmp_path):
    from selenium.webdriver.common.by import By

    rows = _rows(4)
    (tmp_path / "s0").mkdir()
    shutil.copy(
        Path(__file__).resolve().parents[2] / "datasets" / "pcl_stereo" / "stereo_left.png",
        tmp_path / "s0" / "trace_iso.png",
    )
    write_batch_report(tmp_path, rows, {"pipeline_name": "tactile_shape", "wall_seconds": 3.0})
    _open(browser, tmp_path / "report.html")
    assert not _console_errors(browser)
    body = browser.find_elements(By.CSS_SELECTOR, "table.sortable tbody tr")
    assert len(body) == 5
    images = browser.execute_script(
        "return Array.from(document.images).map(function (i) { return i.naturalWidth; });"
    )
    assert len(images) == 3 and all(w > 0 for w in images)  # a thumbnail and two plots
    headers = browser.find_elements(By.CSS_SELECTOR, "table.sortable th")
    outliers = [h for h in headers if h.text.startswith("outliers")][0]
    col = headers.index(outliers)

    def column() -> list[str]:
        cells = browser.find_elements(
            By.CSS_SELECTOR, f"table.sortable tbody td:nth-child({col + 1})"
        )
        return [c.text for c in cells]

    outliers.click()
    assert column() == ["", "100", "101", "102", "103"]
    outliers.click()
    assert column() == ["103", "102", "101", "100", ""]
    shot = _png(browser.get_screenshot_as_png())
    assert _not_blank(shot) > 0.05
    assert not _console_errors(browser)

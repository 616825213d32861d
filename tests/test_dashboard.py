"""asv's dashboard (analysis/dashboard.py, ``make publish``): self-contained and rendered.

The committed results are published into a temporary folder, served on 127.0.0.1 (a free
port, in a thread stopped by the fixture) and loaded in headless Chromium, which can reach
no host but 127.0.0.1 (``--host-resolver-rules``), as on a machine with no network.  What is
checked is read from the rendered page, after asv's JavaScript ran: a small probe script,
added to the test's copy of ``index.html`` only, writes what the page holds into a hidden
``<pre>`` every 250 ms, and ``chromium --dump-dom`` returns the DOM at the end of its virtual
time budget.  The probe reads the summary grid's benchmark links (and whether their
thumbnail plots drew a canvas) and the series flot was given to draw the main graph
(``$('#main-graph').data('plot').getData()``), not the pixels of the canvas.  Without
Chromium (Debian: ``apt-get install chromium``; ``.ci/run`` installs it where it can) the
browser tests skip with the reason.
"""

import html
import itertools
import json
import os
import re
import shutil
from pathlib import Path

import pytest

from analysis import dashboard
from analysis.asv_env import CheckoutExistingEnvironment, checkout_relative

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / ".asv" / "results"
# the graph the test counts: the Peers benchmark has results of both committed machines,
# in both environments (virtualenv and existing-venv), for one code and particle count
GRAPH_BENCH = "bench_peers.Peers.track_ms_per_step"
GRAPH_PARAMS = {"code": "'numba-parallel-linear'", "n": "10000"}

PROBE_JS = r"""
(function () {
  function state() {
    var out = {location: String(window.location), errors: window.__probe_errors};
    if (!window.jQuery) { return out; }
    var $ = window.jQuery;
    out.flot = typeof $.plot;
    out.summary = $('#summarygrid-display a.benchmark-container').map(function () {
      return {name: $(this).attr('href').slice(1), drawn: $(this).find('canvas.flot-base').length > 0};
    }).get();
    out.list_rows = $('#summarylist-body table:visible tbody tr').map(function () {
      return $(this).find('td').first().text().trim();
    }).get();
    var plot = $('#main-graph').data('plot');
    if (plot && $.asv && $.asv.main_json) {
      var r2h = $.asv.main_json.revision_to_hash;
      out.series = $.map(plot.getData(), function (s) {
        var commits = [];
        $.each(s.data, function (i, p) {
          if (p && p[1] !== null && p[1] !== undefined && !isNaN(p[1])) { commits.push(r2h[p[0]] || String(p[0])); }
        });
        return [{label: s.label, commits: commits}];
      });
    }
    return out;
  }
  window.__probe_errors = [];
  window.addEventListener('error', function (e) { window.__probe_errors.push(String(e.message)); });
  setInterval(function () {
    var pre = document.getElementById('sphbench-probe');
    if (!pre) {
      pre = document.createElement('pre'); pre.id = 'sphbench-probe'; pre.style.display = 'none';
      document.body.appendChild(pre);
    }
    pre.textContent = JSON.stringify(state());
  }, 250);
})();
"""

# one worker publishes once and runs one Chromium at a time (make test: --dist loadgroup)
pytestmark = pytest.mark.xdist_group(name="dashboard")
needs_chromium = pytest.mark.skipif(
    dashboard.find_chromium() is None,
    reason="no Chromium (Debian: apt-get install chromium; .ci/run installs it where it can)",
)


@pytest.fixture(scope="module")
def published(tmp_path_factory):
    """The committed results published into a temporary folder, with the probe added."""
    out = tmp_path_factory.mktemp("dashboard") / "html"
    dashboard.publish(out, quiet=True)
    (out / "sphbench-probe.js").write_text(PROBE_JS)
    index = out / "index.html"
    page = index.read_text()
    assert page.count("</body>") == 1
    index.write_text(page.replace("</body>", '<script src="sphbench-probe.js"></script></body>'))
    return out


def rendered(html_dir: Path, page: str = "") -> dict:
    """The probe's last report from ``html_dir``'s index.html at ``#page`` in headless Chromium."""
    with dashboard.serving(html_dir) as base:
        done = dashboard.chromium(
            ["--window-size=1280,1600", "--virtual-time-budget=15000", "--dump-dom", base + page], timeout=120
        )
    match = re.search(r'<pre id="sphbench-probe"[^>]*>(.*?)</pre>', done.stdout, re.S)
    return {"dom": done.stdout, "probe": json.loads(html.unescape(match.group(1))) if match else None}


def committed_points(bench: str, params: dict) -> dict[str, list[str]]:
    """From the committed files: per machine, the commit of every results file (one per
    commit and environment) with a number for ``bench`` at ``params``, in results of the
    benchmark's current version (asv publish shows no other), sorted."""
    current = json.loads((RESULTS / "benchmarks.json").read_text())[bench]
    out: dict[str, list[str]] = {}
    for path in sorted(RESULTS.glob("*/*.json")):
        if path.name == "machine.json":
            continue
        data = json.loads(path.read_text())
        row = data["results"].get(bench)
        if row is None:
            continue
        res = dict(zip(data["result_columns"], row))
        if res.get("version") != current["version"]:
            continue
        combos = list(itertools.product(*res["params"]))
        want = tuple(params[name] for name in current["param_names"])
        if want in combos:
            value = res["result"][combos.index(want)]
            if isinstance(value, (int, float)) and value == value:
                out.setdefault(data["params"]["machine"], []).append(data["commit_hash"])
    return {machine: sorted(commits) for machine, commits in out.items()}


# -- the vendored files and the rewritten page (no browser) -------------------------------


def test_the_vendored_files_are_the_pinned_ones_and_cover_every_cdn_address_of_asv():
    lock = dashboard.load_lock()
    files = dashboard.check_vendored(lock)
    import asv

    page = (Path(asv.__file__).parent / "www" / "index.html").read_text()
    cdn = re.findall(r'(?:src|href)="(https://[^"]+\.(?:js|css))"', page)
    assert len(cdn) == 10 and set(cdn) == set(lock["urls"]), "asv's CDN list changed: update the lock"
    # byte for byte the files asv pinned by integrity, except flot (npm has no minified
    # build) and stupidtable (npm has 1.1.3 only): the deviations the docs name
    differ = set()
    for url in cdn:
        sri = re.search(rf'"{re.escape(url)}" integrity="([^"]+)"', page).group(1)
        content = files[dashboard.vendored_path(lock, url)]
        if dashboard.sri(content, sri.split("-", 1)[0]) != sri:
            differ.add(lock["urls"][url].split("/")[0])
    assert differ == {"flot@0.8.3", "stupid-table-plugin@1.1.3"}


def test_the_vendored_files_are_not_ignored_by_git():
    """They are committed, so a fresh clone publishes with no npm (a `dist/` rule once hid some)."""
    import subprocess

    if not (ROOT / ".git").exists() or shutil.which("git") is None:
        pytest.skip("not a git checkout")
    files = [str(p.relative_to(ROOT)) for p in dashboard.VENDOR.rglob("*") if p.is_file()]
    done = subprocess.run(["git", "check-ignore", "--no-index", *files], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 1 and not done.stdout, f"ignored by git: {done.stdout}"


def test_a_changed_vendored_file_is_refused(tmp_path):
    lock = dashboard.load_lock()
    shutil.copytree(dashboard.VENDOR, tmp_path / "www")
    target = tmp_path / "www" / dashboard.vendored_path(lock, next(iter(lock["urls"])))
    target.write_bytes(target.read_bytes() + b"\n")
    with pytest.raises(dashboard.DashboardError, match="is not the pinned file"):
        dashboard.check_vendored(lock, tmp_path / "www")


def _fake_npm(lock, folder):
    """A stand-in for ``npm pack``: the vendored files packed as npm does (package/...),
    byte for byte the same tarball on every call."""
    import gzip
    import io
    import tarfile

    def fetch(spec, workdir):
        buf = io.BytesIO()
        with tarfile.open(fileobj=buf, mode="w") as tar:
            for member in lock["packages"][spec]["files"]:
                data = (folder / dashboard.package_dir(spec) / member).read_bytes()
                info = tarfile.TarInfo(f"package/{member}")
                info.size = len(data)
                tar.addfile(info, io.BytesIO(data))
        out = workdir / f"{dashboard.package_dir(spec)}.tgz"
        out.write_bytes(gzip.compress(buf.getvalue(), mtime=0))
        return out

    return fetch


def test_vendor_checks_each_tarball_and_file_against_the_lock(tmp_path):
    lock = dashboard.load_lock()
    www = tmp_path / "www"
    shutil.copytree(dashboard.VENDOR, www)
    fetch = _fake_npm(lock, dashboard.VENDOR)
    # not npm's tarball: its sha512 is not the registry's recorded one
    with pytest.raises(dashboard.DashboardError, match="the tarball's integrity is sha512-"):
        dashboard.vendor(www / "lock.json", fetch=fetch)
    # --record takes the fake's hashes; then the same tarballs check, and write the same files
    written = dashboard.vendor(www / "lock.json", record=True, fetch=fetch)
    assert len(written) == sum(len(p["files"]) for p in lock["packages"].values())
    relock = json.loads((www / "lock.json").read_text())
    assert {s: p["files"] for s, p in relock["packages"].items()} == {
        s: p["files"] for s, p in lock["packages"].items()
    }
    assert dashboard.vendor(www / "lock.json", fetch=fetch) == written
    assert dashboard.check_vendored(relock, www) == dashboard.check_vendored(lock)


def test_an_address_the_lock_does_not_pin_is_refused():
    lock = dashboard.load_lock()
    page = '<script src="https://cdn.example.invalid/other-1.0.js"></script>'
    with pytest.raises(dashboard.DashboardError, match="does not pin"):
        dashboard.localise(page, lock, dashboard.check_vendored(lock))


def test_publish_points_every_script_and_stylesheet_at_the_folder(published):
    page = (published / "index.html").read_text()
    tags = re.findall(r"<(?:script|link)\b[^>]*>", page)
    remote = [t for t in tags if re.search(r'(?:src|href)="(?:https?:)?//', t)]
    assert not remote
    local = re.findall(r'(?:src|href)="(vendor/[^"]+)"', page)
    assert len(local) == 10 and all((published / p).is_file() for p in local)


def test_serve_prints_its_address_and_serves_the_folder_until_interrupted(published):
    """make preview's server: 127.0.0.1, a free port, the address on its first line."""
    import signal
    import subprocess
    import sys
    import urllib.request

    cmd = [sys.executable, "-m", "analysis.dashboard", "serve", "--html-dir", str(published)]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        line = proc.stdout.readline()
        url = re.search(r"at (http://127\.0\.0\.1:\d+/) ", line).group(1)
        with urllib.request.urlopen(url + "index.html", timeout=10) as reply:
            assert reply.status == 200 and b'src="vendor/jquery-3.3.1/dist/jquery.min.js"' in reply.read()
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=10) == 0


def test_serve_refuses_a_folder_without_a_dashboard_and_a_bad_port(tmp_path, capsys):
    assert dashboard.main(["serve", "--html-dir", str(tmp_path)]) == 2
    (tmp_path / "index.html").write_text("<html></html>")
    assert dashboard.main(["serve", "--html-dir", str(tmp_path), "--port", "80x"]) == 2
    assert capsys.readouterr().err.splitlines() == [
        f"serve: {tmp_path} has no index.html: run make publish first",
        "serve: --port '80x': not a port (0-65535; 0: a free one)",
    ]


# -- in the browser --------------------------------------------------------------------------


@needs_chromium
def test_the_summary_lists_the_protocol_floor_and_spheric_benchmarks(published):
    probe = rendered(published)["probe"]
    assert probe is not None and probe["location"].startswith("http://127.0.0.1:"), probe
    assert not probe["errors"], probe["errors"]
    names = [b["name"] for b in probe["summary"]]
    committed = [k for k in json.loads((RESULTS / "benchmarks.json").read_text()) if k != "version"]
    assert sorted(names) == sorted(committed)
    for cls in ("Protocol", "Floor", "SphericTest2"):
        assert any(n.startswith(f"bench_protocol.{cls}.") for n in names), cls
    # the thumbnails in view drew their flot canvas
    assert any(b["drawn"] for b in probe["summary"])


@needs_chromium
def test_the_benchmark_list_is_built_and_sorted_by_stupidtable(published):
    """The list page is the one that calls stupidtable (1.1.3 here, where asv pins 1.0.1)."""
    probe = rendered(published, "#/summarylist?sort=0&dir=desc")["probe"]
    assert probe is not None and not probe["errors"], probe
    rows = probe["list_rows"]
    assert len(rows) >= 6 and all(r.startswith("bench_") for r in rows), rows[:5]
    # asv asks stupidtable for the first column, descending (its rows are built ascending)
    assert rows == sorted(rows, reverse=True) and rows != sorted(rows)


@needs_chromium
def test_a_graph_has_a_point_per_committed_commit_for_each_machine(published):
    expected = committed_points(GRAPH_BENCH, GRAPH_PARAMS)
    assert set(expected) == {"vm", "vm-amd-epyc"} and all(expected.values())
    query = "&".join(f"p-{k}={v.replace(chr(39), '%27')}" for k, v in GRAPH_PARAMS.items())
    probe = rendered(published, f"#{GRAPH_BENCH}?{query}")["probe"]
    assert probe is not None and not probe["errors"], probe
    shown: dict[str, list[str]] = {}
    for series in probe["series"]:
        machine = re.search(r"(?:^|; )machine-(.*?)(?:;|$)", series["label"]).group(1)
        shown.setdefault(machine, []).extend(series["commits"])
    # one point per committed commit and environment it ran in, on its machine, nothing else
    assert {m: sorted(c) for m, c in shown.items()} == expected


@needs_chromium
def test_without_its_vendored_files_the_page_shows_asvs_error(published, tmp_path):
    """The control: the same page with vendor/ removed fails as it does offline with the
    CDN addresses, so the tests above see the vendored files, not a network."""
    broken = tmp_path / "html"
    shutil.copytree(published, broken)
    shutil.rmtree(broken / "vendor")
    out = rendered(broken)
    assert out["probe"] is None
    assert "Can not determine continental origin of swallow" in out["dom"]


@needs_chromium
def test_the_asv_page_as_published_by_asv_fails_offline(tmp_path):
    """asv's own index.html (CDN addresses) in the same offline Chromium: its error page."""
    import subprocess
    import sys

    out = tmp_path / "html"
    subprocess.run(
        [sys.executable, "-m", "asv", "publish", "--html-dir", str(out)], cwd=ROOT, capture_output=True, check=True
    )
    assert "Can not determine continental origin of swallow" in rendered(out)["dom"]


# -- result files without local paths ---------------------------------------------------------


def test_the_existing_venv_environment_is_named_by_the_checkout_relative_path(tmp_path, monkeypatch):
    from asv import config, environment

    (tmp_path / "bin").mkdir()
    os.symlink(os.path.realpath(os.sys.executable), tmp_path / "bin" / "python")
    conf = config.Config.load(str(ROOT / "asv.conf.json"))
    monkeypatch.chdir(tmp_path)
    (env,) = environment.get_environments(conf, [f"existing-venv:{tmp_path}/bin/python"])
    assert isinstance(env, CheckoutExistingEnvironment) and environment.is_existing_only([env])
    assert env.name == "existing-pybin_python" and env.python == "bin/python"
    assert checkout_relative("/elsewhere/bin/python", str(tmp_path)) == "/elsewhere/bin/python"


def test_no_committed_result_file_carries_a_local_path():
    files = [
        p
        for folder in (RESULTS, ROOT / "tests" / "fixtures" / "results")
        for p in folder.glob("*/*.json")
        if p.name != "machine.json"
    ]
    assert len(files) > 20
    for path in files:
        data = json.loads(path.read_text())
        # asv's own existing environment: "existing-py_" + the absolute path, "/" -> "_"
        assert "-existing-py_" not in path.name, path
        assert path.name == f"{data['commit_hash'][:8]}-{data['env_name']}.json", path
        assert not os.path.isabs(str(data.get("python"))), path

"""utils/parse_options.sh and the local job runner utils/run_local.sh."""

import re

from conftest import ROOT, run

RUNNER = str(ROOT / "utils" / "run_local.sh")


def _options_script(tmp_path):
    script = tmp_path / "opts.sh"
    script.write_text(
        "#!/usr/bin/env bash\nset -euo pipefail\nnj=1\nuse_gpu=false\nfoo_bar=abc\nhelp_message='usage: opts.sh'\n"
        f". {ROOT}/utils/parse_options.sh\n"
        'echo "nj=$nj use_gpu=$use_gpu foo_bar=$foo_bar rest=$*"\n'
    )
    return script


def test_parse_options_sets_variables(tmp_path):
    s = _options_script(tmp_path)
    out = run(["bash", str(s), "--nj", "4", "--use-gpu", "true", "--foo-bar", "x y", "a", "b"], tmp_path).stdout
    assert out.strip() == "nj=4 use_gpu=true foo_bar=x y rest=a b"


def test_parse_options_rejects_bad_input(tmp_path):
    s = _options_script(tmp_path)
    for args, message in (
        (["--unknown", "1"], "invalid option --unknown"),
        (["--use-gpu", "yes"], "takes true or false"),
        (["--nj"], "needs a value"),
        (["--nj=3"], "not '--name=value'"),
    ):
        proc = run(["bash", str(s), *args], tmp_path, check=False)
        assert proc.returncode != 0 and message in proc.stderr, (args, proc.stderr)
    assert "usage: opts.sh" in run(["bash", str(s), "--help"], tmp_path).stderr


def test_parse_options_config_file(tmp_path):
    s = _options_script(tmp_path)
    conf = tmp_path / "x.conf"
    conf.write_text("nj=7\n")
    assert "nj=7 " in run(["bash", str(s), "--config", str(conf)], tmp_path).stdout


def test_runner_substitutes_job_and_writes_logs(tmp_path):
    run(
        [RUNNER, "JOB=1:3", str(tmp_path / "log/t.JOB.log"), "echo", "job", "JOB", "a b", "|", "tr", "a-z", "A-Z"],
        tmp_path,
    )
    for j in (1, 2, 3):
        lines = (tmp_path / f"log/t.{j}.log").read_text().splitlines()
        assert lines[0] == f"# echo job {j} a\\ b | tr a-z A-Z"
        assert lines[1].startswith("# Started at ")
        assert f"JOB {j} A B" in lines
        assert re.match(r"# Ended \(code 0\) at .*, elapsed time \d+ seconds", lines[-1])


def test_runner_reports_failures_with_log_tail(tmp_path):
    proc = run(
        [RUNNER, "JOB=1:3", str(tmp_path / "f.JOB.log"), "if [ JOB = 2 ]; then echo boom-JOB; exit 3; fi"],
        tmp_path,
        check=False,
    )
    assert proc.returncode == 1
    assert "job 2 failed" in proc.stderr and "boom-2" in proc.stderr and "1 / 3 failed" in proc.stderr
    assert "# Ended (code 3)" in (tmp_path / "f.2.log").read_text()
    assert "# Ended (code 0)" in (tmp_path / "f.1.log").read_text()


def test_runner_single_job_without_range(tmp_path):
    run([RUNNER, str(tmp_path / "one.log"), "true"], tmp_path)
    assert "# Ended (code 0)" in (tmp_path / "one.log").read_text()


def test_runner_max_jobs_run_limits_concurrency(tmp_path):
    # Each job records how many jobs were running when it started.
    cmd = (
        f"mkdir -p {tmp_path}/run; touch {tmp_path}/run/JOB; ls {tmp_path}/run | wc -l > {tmp_path}/count.JOB; "
        f"sleep 0.3; rm {tmp_path}/run/JOB"
    )
    run([RUNNER, "--max-jobs-run", "2", "JOB=1:6", str(tmp_path / "c.JOB.log"), cmd], tmp_path)
    counts = [int((tmp_path / f"count.{j}").read_text()) for j in range(1, 7)]
    assert max(counts) <= 2
    proc = run([RUNNER, "--max-jobs-run", "0", "JOB=1:2", str(tmp_path / "z.JOB.log"), "true"], tmp_path, check=False)
    assert proc.returncode != 0 and "positive integer" in proc.stderr


def test_up_to_date_marker_records_what_the_outputs_were_made_from(tmp_path):
    import os

    check, mark = str(ROOT / "utils" / "up_to_date.sh"), str(ROOT / "utils" / "mark_done.sh")
    inp, conf, out = tmp_path / "input", tmp_path / "conf.yaml", tmp_path / "out"
    inp.write_text("x")
    conf.write_text("a: 1  # a comment\nb: 5e-2\n")
    marker = tmp_path / ".done"
    args = [str(marker), str(inp), str(conf)]
    assert run([check, *args], tmp_path, check=False).returncode == 1  # no marker yet
    # The outputs are verified first: a missing or empty output is never marked done.
    bad = run([mark, "--output", str(out), *args], tmp_path, check=False)
    assert bad.returncode == 1 and f"output {out} was not written" in bad.stderr and not marker.exists()
    out.write_text("")
    bad = run([mark, "--output", str(out), *args], tmp_path, check=False)
    assert bad.returncode == 1 and "is empty" in bad.stderr and not marker.exists()
    out.write_text("y")
    run([mark, "--output", str(out), *args], tmp_path)
    assert run([check, *args], tmp_path).returncode == 0
    # Touching an input, or rewriting a comment of a config, changes nothing ...
    os.utime(inp, (marker.stat().st_mtime + 10, marker.stat().st_mtime + 10))
    conf.write_text("a: 1\nb: 0.05   # the same value\n")
    assert run([check, *args], tmp_path).returncode == 0
    # ... a changed value does, even one written with an older time, and the reason is said.
    conf.write_text("a: 2\nb: 0.05\n")
    os.utime(conf, (0, 0))
    proc = run([check, *args], tmp_path, check=False)
    assert proc.returncode == 1 and f"input {conf} changed" in proc.stdout
    conf.write_text("a: 1\nb: 0.05\n")
    assert run([check, *args], tmp_path).returncode == 0
    assert run([check, "--options", "other", *args], tmp_path, check=False).returncode == 1  # other options
    assert run([check, *args, str(inp)], tmp_path).returncode == 0  # an input named twice is one input
    # A missing input, or a deleted output, is never up to date.
    assert run([check, *args, str(tmp_path / "gone")], tmp_path, check=False).returncode == 1
    out.unlink()
    proc = run([check, *args], tmp_path, check=False)
    assert proc.returncode == 1 and f"it wrote {out}, which has gone missing" in proc.stdout
    # A marker of an older vsynth (an empty file) is not trusted.
    marker.write_text("")
    assert run([check, *args], tmp_path, check=False).returncode == 1


def test_digest_cache_keeps_one_entry_per_file_and_survives_damaged_entries(tmp_path):
    """The cache behind the checks (exp/.digests/): an entry per file digested or signed, written
    by the step that computed it; a changed file is read again, a damaged or foreign entry is
    ignored (never a wrong answer), and the one-file cache of before goes."""
    import json
    import os

    check, mark = str(ROOT / "utils" / "up_to_date.sh"), str(ROOT / "utils" / "mark_done.sh")
    (tmp_path / "exp").mkdir()
    old = tmp_path / "exp/.digests.json"
    old.write_text("{}")
    inp, table, out = tmp_path / "input.bin", tmp_path / "feats.scp", tmp_path / "out"
    inp.write_bytes(b"x" * 1000)
    table.write_text(f"u1 {inp}\n")
    out.write_text("y")
    marker = tmp_path / ".done"
    args = [str(marker), str(inp), str(table)]
    run([mark, "--output", str(out), *args], tmp_path)
    entries = sorted((tmp_path / "exp/.digests").rglob("*.json"))
    kinds = {p.relative_to(tmp_path / "exp/.digests").parts[0] for p in entries}
    assert kinds == {"d", "s"} and not old.exists(), entries
    keys = {json.loads(p.read_text())["key"] for p in entries}
    assert {str(inp.resolve()), str(table)} <= keys, keys
    assert run([check, *args], tmp_path).returncode == 0
    for p in entries:  # every entry cut short, or another file's: ignored, the files read again
        p.write_text(p.read_text()[:10])
    assert run([check, *args], tmp_path).returncode == 0
    for p in sorted((tmp_path / "exp/.digests").rglob("*.json")):
        e = json.loads(p.read_text())
        e["key"] = "/somewhere/else"
        p.write_text(json.dumps(e))
    assert run([check, *args], tmp_path).returncode == 0
    # The content changed under the same size (a new time): the cached digest is not used.
    inp.write_bytes(b"z" * 1000)
    os.utime(inp, ns=(inp.stat().st_mtime_ns + 10**9,) * 2)
    proc = run([check, *args], tmp_path, check=False)
    assert proc.returncode == 1 and f"input {table} changed" in proc.stdout, proc.stdout  # the scp names its file

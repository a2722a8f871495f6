"""The sweep store never traps or discards a user's work (issue 13, items 2, 3, 5, 9, 10):

- every argument is checked before the parts folder or any file exists, and an attempt
  that saved nothing leaves no parts folder behind;
- damaged parts (truncated, bytes flipped, empty) are found before any computation and
  reported in one line naming the files to delete;
- a parts folder without its manifest is never deleted: ``resume`` adopts the parts only
  when each one records this sweep's id;
- refusals say what is going on (another process running the sweep, a different sweep,
  a computed sweep whose final write was interrupted) and speak flags in the CLI;
- no temporary survives a kill during the final write once the sweep is completed.

The stand-in backend of ``test_sweep_store`` is used (no integration), except where noted.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from vibrissa.cli import main
from vibrissa.sweeps import SweepExistsError, SweepStoreError, sweep
from vibrissa.sweeps import backend as sweeps_backend
from vibrissa.sweeps import store

from test_sweep_store import AXES, BASE, Backend, _crash_on, parts, same

# The CLI spelling of BASE and AXES (BASE is the foveal dual case with t_end = 3).
CLI_SWEEP = ["sweep", "--mode", "foveal", "--adaptor", "dual", "--t-end", "3",
             "--gamma", "10,20,30,40", "--sigma", "0.1,0.5,0.9", "--quiet"]


@pytest.fixture
def backend(monkeypatch):
    b = Backend()
    monkeypatch.setattr(sweeps_backend, "evaluate", b)
    return b


def interrupted(out: Path, backend: Backend, chunk: int = 4, crash_at: int = 3) -> list[str]:
    """An interrupted sweep of BASE x AXES at ``out``; returns its part files."""
    backend.on_call = _crash_on(backend.calls + crash_at)
    with pytest.raises(RuntimeError, match="machine on fire"):
        sweep(BASE, out=out, chunk=chunk, **AXES)
    backend.on_call = None
    return parts(out)


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def unchanged(folder: Path, kept: dict[str, bytes]) -> bool:
    """The folder holds what ``kept`` did, the lock aside: every run, a refused one too,
    takes the lock and writes its pid and time into it (the time moved at a second's
    boundary between two runs of this process)."""
    now = snapshot(folder)
    return {k: v for k, v in now.items() if k != "lock"} == {k: v for k, v in kept.items() if k != "lock"} \
        and ("lock" in now) == ("lock" in kept)


def one_line(text: str) -> str:
    # BASE ends (3 s) before the default transient (5 s): a run that computed logs that
    # once; the refusal that follows it must still be one line
    text = "\n".join(line for line in text.splitlines()
                     if "points end at or before the transient" not in line).strip()
    assert text and "\n" not in text, text
    assert "Traceback" not in text and "allow_pickle" not in text, text
    return text


# ----------------------------------------------------------------------------- item 2
BAD_ARGUMENTS = [
    (dict(rtol=5), ValueError, r"rtol must be in"),
    (dict(rtol=1e-20), ValueError, r"rtol must be in"),
    (dict(max_steps=0), ValueError, r"max_steps must be a positive integer"),
    (dict(max_steps=2 ** 70), ValueError, r"max_steps .* \(too large\)"),
    (dict(max_events=2 ** 63), ValueError, r"max_events .* \(too large\)"),
    (dict(k_max=float("nan")), ValueError, r"k_max must be > 0"),
    (dict(hysteresis=float("inf")), ValueError, r"hysteresis must be finite"),
    (dict(transient=-1.0), ValueError, r"transient must be"),
    (dict(workers=0), ValueError, r"workers must be a positive integer"),
    (dict(workers=2 ** 31), ValueError, r"workers .* \(too large\)"),
    (dict(chunk=0), ValueError, r"chunk must be a positive integer"),
    (dict(chunk=1.5), ValueError, r"chunk must be a positive integer"),
    (dict(progress=5), TypeError, r"progress must be None or a function"),
    (dict(resume="yes"), ValueError, r"resume must be True or False"),
    (dict(overwrite=1), ValueError, r"overwrite must be True or False"),
    (dict(resume=True, overwrite=True), ValueError, r"resume=True and overwrite=True exclude each other"),
    (dict(gamma=[10.0, -1.0]), ValueError, r"axis 'gamma': value -1.0 is invalid"),
]


@pytest.mark.parametrize("kwargs,exc,match", BAD_ARGUMENTS)
def test_bad_arguments_are_refused_before_any_file_exists(backend, tmp_path, kwargs, exc, match):
    out = tmp_path / "s.zarr"
    axes = dict(AXES, **{k: v for k, v in kwargs.items() if k in AXES})
    kwargs = {k: v for k, v in kwargs.items() if k not in AXES}
    with pytest.raises(exc, match=match):
        sweep(BASE, out=out, **kwargs, **axes)
    assert backend.calls == 0
    assert list(tmp_path.iterdir()) == []
    sweep(BASE, out=out, **AXES)  # and the plain run that follows is not refused


@pytest.mark.parametrize("kwargs,exc,match", [c for c in BAD_ARGUMENTS
                                             if not {"resume", "overwrite"} & set(c[0])])
def test_bad_arguments_on_resume_leave_the_stored_sweep_as_it_was(backend, tmp_path, kwargs, exc, match):
    out = tmp_path / "s.zarr"
    interrupted(out, backend)
    before, calls = snapshot(store.parts_dir(out)), backend.calls
    axes = dict(AXES, **{k: v for k, v in kwargs.items() if k in AXES})
    kwargs = {k: v for k, v in kwargs.items() if k not in AXES}
    with pytest.raises(exc, match=match):
        sweep(BASE, out=out, resume=True, **kwargs, **axes)
    assert backend.calls == calls and snapshot(store.parts_dir(out)) == before
    same(sweep(BASE, out=out, resume=True, **AXES), sweep(BASE, **AXES))


def test_a_failure_before_the_first_saved_chunk_leaves_no_parts_folder(backend, tmp_path):
    # e.g. an option or value that only the compiled core refuses, at its first call
    out = tmp_path / "s.zarr"
    backend.on_call = _crash_on(1)
    with pytest.raises(RuntimeError):
        sweep(BASE, out=out, chunk=4, **AXES)
    assert list(tmp_path.iterdir()) == []
    backend.on_call = None
    same(sweep(BASE, out=out, **AXES), sweep(BASE, **AXES))  # not refused as "interrupted"


@pytest.mark.parametrize("argv,match", [
    (["--rtol", "5"], "rtol must be in"),
    (["--rtol", "1e-20"], "rtol must be in"),
    (["--max-steps", "9223372036854775808"], "--max-steps must be a positive integer"),
    (["--workers", "2147483648"], "workers must be a positive integer"),
    (["--chunk", "0"], "chunk must be a positive integer"),
])
def test_cli_bad_options_exit_2_in_one_line_and_write_nothing(backend, tmp_path, capsys, argv, match):
    out = tmp_path / "s.zarr"
    assert main(CLI_SWEEP + argv + ["--out", str(out)]) == 2
    assert match in one_line(capsys.readouterr().err)
    assert list(tmp_path.iterdir()) == [] and backend.calls == 0
    assert main(CLI_SWEEP + ["--out", str(out)]) == 0  # the next plain run is not refused


def test_cli_resume_and_overwrite_exclude_each_other(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        main(CLI_SWEEP + ["--out", str(tmp_path / "s.zarr"), "--resume", "--overwrite"])
    assert info.value.code == 2 and "not allowed with argument" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------------- item 3
def _truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def _flip_data_byte(path: Path) -> None:
    data = bytearray(path.read_bytes())
    i = data.index(b"\x93NUMPY", data.index(b"metrics.npy")) + 200  # inside the metrics array
    data[i] ^= 0x5A
    path.write_bytes(bytes(data))


def _flip_header_byte(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[data.index(b"\x93NUMPY") + 20] ^= 0x01  # the .npy header (dtype/shape text)
    path.write_bytes(bytes(data))


def _empty(path: Path) -> None:
    path.write_bytes(b"")


def _zeros(path: Path) -> None:
    path.write_bytes(bytes(path.stat().st_size))


@pytest.mark.parametrize("damage,why", [
    (_truncate, "not a complete .npz archive"),
    (_flip_data_byte, "its contents do not match their checksums"),
    (_flip_header_byte, "its contents do not match their checksums"),
    (_empty, "empty file"),
    (_zeros, "not a complete .npz archive"),
])
def test_a_damaged_part_is_found_before_any_computation(backend, tmp_path, damage, why):
    out = tmp_path / "s.zarr"
    names = interrupted(out, backend)
    assert len(names) == 2
    bad = store.parts_dir(out) / names[1]
    damage(bad)
    calls = backend.calls
    with pytest.raises(SweepStoreError) as info:
        sweep(BASE, out=out, resume=True, **AXES)
    msg = one_line(str(info.value))
    assert f"sweep part {str(bad)!r} is unreadable ({why}" in msg
    assert msg.endswith("delete it and run again with resume=True to recompute its 4 points")
    assert one_line(info.value.cli).endswith("delete it and run again with --resume to recompute its 4 points")
    assert backend.calls == calls  # nothing was computed
    with pytest.raises(SweepStoreError, match="unreadable"):  # also found without resume
        sweep(BASE, out=out, **AXES)
    bad.unlink()  # following the message completes the sweep with the same bits
    backend.points = 0
    same(sweep(BASE, out=out, resume=True, chunk=4, **AXES), sweep(BASE, **AXES))
    assert backend.points == 8 + 12  # the deleted part and the 4 never saved; then the reference


def test_several_damaged_parts_are_named_in_one_line(backend, tmp_path, capsys):
    out = tmp_path / "s.zarr"
    names = interrupted(out, backend, chunk=3, crash_at=4)
    pdir = store.parts_dir(out)
    _empty(pdir / names[0])
    _truncate(pdir / names[2])
    calls = backend.calls
    assert main(CLI_SWEEP + ["--out", str(out), "--resume"]) == 2
    err = one_line(capsys.readouterr().err)
    assert f"2 sweep parts in {str(pdir)!r} are unreadable: {names[0]} (empty file), {names[2]} (not a complete" in err
    assert err.endswith("delete them and run again with --resume to recompute their 6 points")
    assert backend.calls == calls


def test_every_flipped_byte_of_a_part_is_detected_or_harmless(backend, tmp_path):
    import zipfile

    out = tmp_path / "s.zarr"
    name = interrupted(out, backend, chunk=6, crash_at=2)[0]
    ps = store.PartsStore(out)
    path = ps.dir / name
    good = path.read_bytes()
    want = ps.read_part(0, 6, len(sweeps_backend.METRICS))
    payload = set()  # the bytes of the stored arrays (each .npy member: header and data)
    with zipfile.ZipFile(path) as zf:
        for info in zf.infolist():
            at = info.header_offset  # local header: 30 bytes, name, its own extra field
            start = at + 30 + len(info.filename) + int.from_bytes(good[at + 28:at + 30], "little")
            payload.update(range(start, start + info.compress_size))
    missed = []
    for i in range(len(good)):
        data = bytearray(good)
        data[i] ^= 0xFF
        path.write_bytes(bytes(data))
        try:
            ps.verify(12, len(sweeps_backend.METRICS), store.sweep_id(ps.manifest()))
        except SweepStoreError as exc:
            one_line(str(exc))
            continue
        # not detected: a byte of zip metadata that changes nothing (e.g. a timestamp)
        got = ps.read_part(0, 6, len(sweeps_backend.METRICS))
        assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1]) and got[2] == want[2], i
        missed.append(i)
    path.write_bytes(good)
    assert len(payload) > 0.5 * len(good) and not payload & set(missed)


# ----------------------------------------------------------------------------- item 5
def test_resume_with_the_manifest_deleted_adopts_only_this_sweeps_parts(backend, tmp_path, capsys):
    out = tmp_path / "s.zarr"
    names = interrupted(out, backend)
    pdir = store.parts_dir(out)
    (pdir / "manifest.json").unlink()
    kept = snapshot(pdir)
    with pytest.raises(SweepExistsError) as info:  # a plain run: refused, nothing deleted
        sweep(BASE, out=out, **AXES)
    assert "holds 2 finished part(s) of a sweep but no manifest.json; pass resume=True" in str(info.value)
    assert unchanged(pdir, kept)
    assert main(CLI_SWEEP + ["--out", str(out)]) == 2
    assert "no manifest.json; pass --resume to check" in one_line(capsys.readouterr().err)

    other = dict(gamma=[10.0, 20.0, 30.0, 41.0], sigma=AXES["sigma"])  # a different sweep
    with pytest.raises(SweepStoreError) as info:
        sweep(BASE, out=out, resume=True, **other)
    msg = one_line(str(info.value))
    assert "2 sweep parts" in msg and "cannot be shown to belong to this sweep" in msg
    assert unchanged(pdir, kept)

    backend.points = 0
    resumed = sweep(BASE, out=out, resume=True, chunk=4, **AXES)
    assert backend.points == 4  # only the points that were never saved
    same(resumed, sweep(BASE, **AXES))
    assert not pdir.exists() and len(names) == 2


def test_parts_without_an_id_and_without_a_manifest_are_refused_not_deleted(backend, tmp_path, monkeypatch):
    out = tmp_path / "s.zarr"
    write = store.PartsStore.write_part
    monkeypatch.setattr(store.PartsStore, "write_part",  # as written before parts had ids
                        lambda self, a, b, m, s, msg, sweep="": write(self, a, b, m, s, msg, ""))
    interrupted(out, backend)
    monkeypatch.undo()
    monkeypatch.setattr(sweeps_backend, "evaluate", backend)
    pdir = store.parts_dir(out)
    (pdir / "manifest.json").unlink()
    kept = snapshot(pdir)
    with pytest.raises(SweepStoreError, match="records no sweep id") as info:
        sweep(BASE, out=out, resume=True, **AXES)
    assert "--overwrite" in info.value.cli and unchanged(pdir, kept)


def test_cli_resume_with_the_manifest_deleted_completes(backend, tmp_path, capsys):
    out = tmp_path / "s.zarr"
    interrupted(out, backend)
    (store.parts_dir(out) / "manifest.json").unlink()
    backend.points = 0
    assert main(CLI_SWEEP + ["--out", str(out), "--resume", "--chunk", "4"]) == 0
    assert backend.points == 4 and "12 points, 0 failed" in capsys.readouterr().out
    same(store.open_dataset(out), sweep(BASE, **AXES))


# ----------------------------------------------------------------------------- item 9
HOLDER = textwrap.dedent(r"""
    import sys, time
    from pathlib import Path
    from vibrissa.sweeps.store import PartsStore
    p = PartsStore(Path(sys.argv[1]))
    p.acquire()
    print("locked", flush=True)
    time.sleep(120)
""")


def test_a_sweep_running_in_another_process_is_reported_as_running(backend, tmp_path, capsys):
    out = tmp_path / "s.zarr"
    interrupted(out, backend)
    kept = snapshot(store.parts_dir(out))
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "locked"
        for kwargs in (dict(), dict(resume=True), dict(overwrite=True)):
            with pytest.raises(SweepStoreError) as info:
                sweep(BASE, out=out, **kwargs, **AXES)
            msg = one_line(str(info.value))
            assert msg.startswith(f"another process is running the sweep in {str(store.parts_dir(out))!r} "
                                  f"(pid {proc.pid} on host ")
            assert "interrupted" not in msg and "resume" not in msg
        for flag in ([], ["--resume"], ["--overwrite"]):
            assert main(CLI_SWEEP + ["--out", str(out)] + flag) == 2
            err = one_line(capsys.readouterr().err)
            assert "another process is running the sweep" in err and f"pid {proc.pid}" in err
            assert "=True" not in err
        assert snapshot(store.parts_dir(out)) == {**kept, "lock": (store.parts_dir(out) / "lock").read_bytes()}
    finally:
        proc.kill()
        proc.wait()
        proc.stdout.close()
    same(sweep(BASE, out=out, resume=True, **AXES), sweep(BASE, **AXES))  # free again


def test_refusals_say_what_is_stored_in_cli_words(backend, tmp_path, capsys, monkeypatch):
    out = tmp_path / "s.zarr"
    interrupted(out, backend)
    assert main(CLI_SWEEP + ["--out", str(out)]) == 2
    err = one_line(capsys.readouterr().err)
    assert "an interrupted sweep is stored in" in err and "(8 of 12 points done)" in err
    assert err.endswith("pass --resume to complete it or --overwrite to discard it")

    assert main(CLI_SWEEP[:-3] + ["--sigma", "0.1,0.6", "--quiet", "--out", str(out)]) == 2
    err = one_line(capsys.readouterr().err)
    assert "holds an interrupted sweep that differs from this one (in axes" in err
    assert "discard it with --overwrite" in err and "--resume" not in err
    assert main(CLI_SWEEP[:-3] + ["--sigma", "0.1,0.6", "--quiet", "--out", str(out), "--resume"]) == 2
    err = one_line(capsys.readouterr().err)
    assert "refusing to resume" in err and "discard it with --overwrite" in err

    # computed, but killed between the final write and the cleanup
    monkeypatch.setattr(store, "write_dataset", lambda *a, **k: (_ for _ in ()).throw(SystemExit("killed")))
    with pytest.raises(SystemExit):
        sweep(BASE, out=out, resume=True, **AXES)
    monkeypatch.undo()
    monkeypatch.setattr(sweeps_backend, "evaluate", backend)
    calls = backend.calls
    assert main(CLI_SWEEP + ["--out", str(out)]) == 2
    err = one_line(capsys.readouterr().err)
    assert "the sweep is computed (all 12 points are stored in" in err
    assert "pass --resume to write it without computing anything" in err
    assert main(CLI_SWEEP + ["--out", str(out), "--resume"]) == 0 and backend.calls == calls
    assert main(CLI_SWEEP + ["--out", str(out)]) == 2
    assert "exists; pass --resume to reuse it or --overwrite to replace it" in one_line(capsys.readouterr().err)


def test_ctrl_c_in_the_cli_names_the_flag(backend, tmp_path, capsys):
    out = tmp_path / "s.zarr"
    backend.on_call = lambda i: os.kill(os.getpid(), signal.SIGINT) if i == 2 else None
    assert main(CLI_SWEEP + ["--out", str(out), "--chunk", "4"]) == 130
    err = capsys.readouterr().err
    assert "8 of 12 points are saved in" in err and "run again with --resume to complete it" in err
    assert "resume=True" not in err


# ----------------------------------------------------------------------------- item 10
KILLED_WRITER = textwrap.dedent(r"""
    import os, signal, sys
    from pathlib import Path
    import numpy as np
    import xarray as xr
    sys.path.insert(0, sys.argv[3])
    from test_sweep_store import AXES, BASE, Backend
    from vibrissa.sweeps import backend, sweep
    backend.evaluate = Backend()

    def killed(self, target=None, *args, **kwargs):   # half of the final file, then SIGKILL
        if target is not None:  # to_zarr; a netCDF file is built in memory, its file open
            Path(target).mkdir(parents=True, exist_ok=True)
            (Path(target) / "half-written").write_bytes(b"x" * 1000)
        os.kill(os.getpid(), signal.SIGKILL)
    xr.Dataset.to_zarr = killed
    xr.Dataset.to_netcdf = killed
    sweep(BASE, out=sys.argv[1], chunk=int(sys.argv[2]), **AXES)
""")


@pytest.mark.parametrize("suffix", [".zarr", ".nc"])
def test_no_temporary_survives_a_kill_during_the_final_write(backend, tmp_path, suffix):
    out = tmp_path / f"s{suffix}"
    proc = subprocess.run([sys.executable, "-c", KILLED_WRITER, str(out), "5",
                           str(Path(__file__).parent)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    left = sorted(p.name for p in store.parts_dir(out).iterdir())
    assert any(".tmp" in name for name in left), left  # the half-written final file
    assert not out.exists()
    # an orphan as left next to OUT by earlier versions of the final write
    legacy = tmp_path / f"s{suffix}.tmp1a2b3c4d"
    (legacy / out.name).mkdir(parents=True)
    (legacy / out.name / "half-written").write_bytes(b"x")
    unrelated = tmp_path / f"s{suffix}.tmp-notes"  # not shaped like one: left alone
    unrelated.mkdir()
    (unrelated / "mine.txt").write_text("keep")

    calls = backend.calls
    resumed = sweep(BASE, out=out, resume=True, **AXES)
    assert backend.calls == calls  # every point was on disk: nothing computed
    same(resumed, sweep(BASE, **AXES))
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([out.name, unrelated.name])


# ----------------------------------------------------------------------------- finished files
@pytest.mark.parametrize("suffix", [".zarr", ".nc"])
def test_a_finished_file_resumes_to_what_was_written_and_a_damaged_one_is_refused(backend, tmp_path, suffix):
    """Resuming a finished sweep file checks the digest of its values: the file read back
    is what the sweep returned; a lost .zarr chunk file (read back as the fill value, e.g.
    every status 0 while the messages still name failures) or a changed value is refused."""
    backend.fail_point = lambda s: s.gamma == 20
    out = tmp_path / f"s{suffix}"
    first = sweep(BASE, out=out, **AXES)
    assert (first.status.values != 0).any()
    assert first.attrs[store.DIGEST_ATTR] == store.data_digest(first)
    calls = backend.calls
    again = sweep(BASE, out=out, resume=True, **AXES)
    same(again, first)
    assert again.attrs[store.DIGEST_ATTR] == first.attrs[store.DIGEST_ATTR] and backend.calls == calls
    if suffix == ".zarr":
        lost = [p for p in (out / "status").rglob("*") if p.is_file() and not p.name.startswith(".")
                and p.name != "zarr.json"]
        assert lost
        for p in lost:
            p.unlink()
    else:
        import xarray as xr

        ds = store.open_dataset(out)
        ds["e_rms"].values[0, 0] += 1.0
        out.unlink()
        ds.to_netcdf(out, engine="h5netcdf")
        xr.open_dataset(out, engine="h5netcdf").close()
    with pytest.raises(SweepStoreError, match=r"is damaged: its values do not match the digest"):
        sweep(BASE, out=out, resume=True, **AXES)
    assert backend.calls == calls


def test_a_negative_zero_is_a_named_difference_not_a_damaged_part(backend, tmp_path):
    """-0.0 and 0.0 give different sweep ids (the ids hash the JSON text): resuming with
    the other one names the field instead of calling the stored parts unreadable, and a
    finished file is not returned for the other request."""
    out = tmp_path / "s.zarr"
    interrupted(out, backend)
    other = BASE.replace(phi0=-0.0)
    with pytest.raises(SweepStoreError, match=r"differs .*base") as info:
        sweep(other, out=out, resume=True, **AXES)
    assert "phi0" in str(info.value) and "unreadable" not in str(info.value)
    sweep(BASE, out=out, resume=True, **AXES)
    with pytest.raises(SweepStoreError, match=r"refusing to resume .*base.*phi0"):
        sweep(other, out=out, resume=True, **AXES)


# ----------------------------------------------------------------------------- signals
def _signals_later(*delays_and_signals):
    """Send this process each (delay, signal) from a timer thread, as a terminal would."""
    import threading

    for delay, sig in delays_and_signals:
        threading.Timer(delay, os.kill, (os.getpid(), sig)).start()


def test_a_second_ctrl_c_stops_at_once_during_a_long_chunk(backend, tmp_path):
    """Signals are handled while a chunk computes (the chunk runs in a background
    thread): two Ctrl-C during a 30-s chunk stop the sweep long before the chunk ends,
    with the chunks saved before it kept."""
    out = tmp_path / "s.zarr"

    def slow(i):
        if i == 2:
            _signals_later((0.3, signal.SIGINT), (0.6, signal.SIGINT))
            time.sleep(30.0)

    backend.on_call = slow
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        sweep(BASE, out=out, chunk=4, **AXES)
    assert time.monotonic() - t0 < 15.0
    assert len(parts(out)) == 1
    backend.on_call = None
    same(sweep(BASE, out=out, resume=True, **AXES), sweep(BASE, **AXES))


def test_sigterm_saves_the_current_chunk_like_ctrl_c(backend, tmp_path):
    out = tmp_path / "s.zarr"
    backend.on_call = lambda i: os.kill(os.getpid(), signal.SIGTERM) if i == 2 else None
    with pytest.raises(store.SweepInterrupted, match=r"8 of 12 points are saved"):
        sweep(BASE, out=out, chunk=4, **AXES)
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # the default is back
    backend.on_call = None
    same(sweep(BASE, out=out, resume=True, **AXES), sweep(BASE, **AXES))


def test_ctrl_c_during_the_last_chunk_still_writes_the_finished_sweep(backend, tmp_path):
    out = tmp_path / "s.zarr"
    backend.on_call = lambda i: os.kill(os.getpid(), signal.SIGINT) if i == 3 else None
    ds = sweep(BASE, out=out, chunk=4, **AXES)
    assert out.exists() and not store.parts_dir(out).exists()
    backend.on_call = None
    same(ds, sweep(BASE, **AXES))


@pytest.mark.parametrize("module, name, other, entry", [
    ("provenance", "version", "0.0.0+other", "vibrissa_version"),
    # the version does not change with every change of the integrator or the model: the
    # engine's fingerprint (their sources as installed) does
    ("runtime_build", "engine_fingerprint", "0123456789abcdef", "engine"),
])
def test_an_interrupted_sweep_is_not_completed_by_another_version_or_build(backend, tmp_path, monkeypatch,
                                                                           module, name, other, entry):
    import importlib

    mod = importlib.import_module(f"vibrissa.{module}")
    assert getattr(mod, name)() == getattr(mod, name)() != other
    out = tmp_path / "s.zarr"
    interrupted(out, backend)
    monkeypatch.setattr(mod, name, lambda: other)
    with pytest.raises(SweepStoreError, match=rf"differs .*{entry}"):
        sweep(BASE, out=out, resume=True, **AXES)
    monkeypatch.undo()
    monkeypatch.setattr(sweeps_backend, "evaluate", backend)
    same(sweep(BASE, out=out, resume=True, **AXES), sweep(BASE, **AXES))


def test_a_failed_start_releases_the_lock(backend, tmp_path, monkeypatch):
    out = tmp_path / "s.zarr"

    def refuse(self, manifest):
        raise PermissionError("no room")
    monkeypatch.setattr(store.PartsStore, "write_manifest", refuse)
    with pytest.raises(PermissionError):
        sweep(BASE, out=out, **AXES)
    monkeypatch.undo()
    monkeypatch.setattr(sweeps_backend, "evaluate", backend)
    same(sweep(BASE, out=out, overwrite=True, **AXES), sweep(BASE, **AXES))


@pytest.mark.parametrize("suffix", [".zarr", ".nc"])
def test_finished_files_of_every_kind_resume_with_their_digest(backend, tmp_path, suffix):
    """Text axes (mode, adaptor, plant), a noise_seed axis and a point list read back
    with the digest they were written with."""
    from vibrissa.sweeps import sweep_points

    runs = [
        (lambda out, **kw: sweep(BASE, out=out, mode=["foveal", "passive"], adaptor=["dual", "decay"],
                                 plant=["rod", "elastic:2"], **kw)),
        (lambda out, **kw: sweep(BASE, out=out, noise_seed=[0, 3],
                                 noise=dict(bound=0.01, band=(10, 100), count=3), **kw)),
        (lambda out, **kw: sweep_points([BASE.replace(gamma=g, plant=p) for g in (10.0, 30.0)
                                         for p in ("rod", "elastic:2")], out=out, **kw)),
    ]
    for i, run in enumerate(runs):
        out = tmp_path / f"s{i}{suffix}"
        first = run(out)
        again = run(out, resume=True)
        assert again.attrs[store.DIGEST_ATTR] == first.attrs[store.DIGEST_ATTR]


def test_a_part_of_another_sweep_is_refused_on_resume_though_the_manifest_is_ours(backend, tmp_path):
    """A part copied in from another sweep's folder (same point range, another sweep id)
    is named and refused before any computation, with the manifest intact."""
    ours, theirs = tmp_path / "ours.zarr", tmp_path / "theirs.zarr"
    names = interrupted(ours, backend)
    backend.on_call = _crash_on(backend.calls + 3)
    with pytest.raises(RuntimeError, match="machine on fire"):
        sweep(BASE, out=theirs, chunk=4, gamma=[11.0, 21.0, 31.0, 41.0], sigma=AXES["sigma"])
    backend.on_call = None
    assert parts(theirs) == names
    (store.parts_dir(ours) / names[0]).write_bytes((store.parts_dir(theirs) / names[0]).read_bytes())
    calls = backend.calls
    with pytest.raises(SweepStoreError, match="written by a different sweep"):
        sweep(BASE, out=ours, resume=True, chunk=4, **AXES)
    assert backend.calls == calls


def test_a_changed_text_value_of_a_finished_file_is_found_by_its_digest(backend, tmp_path):
    """The digest covers the text variables too (the failure messages)."""
    backend.fail_point = lambda s: s.gamma == 20
    out = tmp_path / "s.nc"
    sweep(BASE, out=out, **AXES)
    ds = store.open_dataset(out)
    failed = np.argwhere(ds.status.values != 0)[0]
    ds["message"].values[tuple(failed)] = "something else"
    out.unlink()
    ds.to_netcdf(out, engine="h5netcdf")
    with pytest.raises(SweepStoreError, match=r"is damaged: its values do not match the digest"):
        sweep(BASE, out=out, resume=True, **AXES)

"""POV-Ray's start-up, in and out of the sandbox: its start-up race and the memory limit.

Two ways a run failed before the scene was parsed (docs/render.md, "The sandbox"):

- POV-Ray 3.7's start-up race: its main thread waits 2 to 3 s for its worker thread and can
  miss the worker's notification; it then prints ``Timed out waiting for worker thread
  startup`` and exits 1, which was taken for a plain failure of the scene. Here the real
  POV-Ray is made to lose the race with gdb (the main thread held between its check and its
  wait), and a shell script around the real POV-Ray fails the first starts with its exact
  words (as tests/render/test_reliability.py makes it crash); the run is run again.
- glibc's malloc arenas: each POV-Ray thread reserved 64 MiB of address space, so
  ``RLIMIT_AS`` measured the threads more than the scene and a trivial scene failed under the
  smallest memory limit a scenario may set (256 MiB). The sandbox runs with one arena.
"""

from __future__ import annotations

import shutil
import sys
import textwrap
from pathlib import Path

import pytest

import scenes
from render import povray, sandbox, slits
from tests.fixtures_render import TINY

pytestmark = pytest.mark.povray

SCENE = "#version 3.7;\ncamera { location <0, 0, -3> look_at 0 }\nsphere { 0, 1 pigment { rgb 1 } }\n"
LIMITS = sandbox.Limits(wall_seconds=60, cpu_seconds=60, memory_mib=2048)


def _script(path: Path, body: str) -> Path:
    path.write_text("#!/bin/bash\n" + textwrap.dedent(body))
    path.chmod(0o755)
    return path


def _not_starting(tmp_path: Path, failures: int) -> Path:
    """POV-Ray that fails its first ``failures`` starts as POV-Ray 3.7 does when it loses its start-up race."""
    count = tmp_path / "starts"
    real = povray.find_povray()
    return _script(
        tmp_path / "povray",
        f"""
        [ "$1" = --version ] && exec {real} --version
        n=$(cat {count} 2>/dev/null || echo 0)
        echo $((n + 1)) > {count}
        if [ "$n" -lt {failures} ]; then
          echo "povray: cannot open the user configuration file $HOME/.povray/3.7/povray.conf" >&2
          echo "{povray.STARTUP_TIMEOUT}" >&2
          exit 1
        fi
        exec {real} "$@"
        """,
    )


def test_a_run_that_did_not_start_is_run_again(tmp_path, caplog):
    executable = str(_not_starting(tmp_path, failures=2))
    (tmp_path / "scene.pov").write_text(SCENE)
    povray.run(executable, tmp_path, "scene.pov", "out.png", 8, 6)
    assert povray.read_png16(tmp_path / "out.png").shape == (6, 8, 3)
    assert f'POV-Ray did not start ("{povray.STARTUP_TIMEOUT}") rendering' in caplog.text
    assert "(retry 1 of 2)" in caplog.text and "(retry 2 of 2)" in caplog.text


@pytest.mark.parametrize("sandboxed", [True, False], ids=["unconfined sandbox", "plain runner"])
def test_a_run_that_never_starts_says_so(tmp_path, sandboxed):
    """After the retries the error names POV-Ray's start-up, not the scene (and no sandbox-refusal text)."""
    executable = str(_not_starting(tmp_path, failures=99))
    (tmp_path / "scene.pov").write_text(SCENE)
    box = sandbox.Sandbox(read=(), limits=LIMITS, confine=False) if sandboxed else None
    with pytest.raises(povray.PovrayStartupError) as caught:
        povray.run(executable, tmp_path, "scene.pov", "out.png", 8, 6, sandbox=box)
    assert not isinstance(caught.value, sandbox.SandboxLimitError)
    text = str(caught.value)
    assert f'POV-Ray did not start: "{povray.STARTUP_TIMEOUT}"' in text and "start-up race" in text
    assert "the sandbox (render/sandbox.py)" not in text
    assert (tmp_path / "starts").read_text().strip() == str(povray.RETRIES + 1)


def test_a_slit_batch_that_did_not_start_is_run_again(tmp_path, caplog):
    scenario = scenes.load_scenario(TINY, width=12, height=8)
    executable = str(_not_starting(tmp_path, failures=1))
    run = slits.render_slits(
        scenes.scene_text(scenario.scene),
        scenario.cameras[0],
        tmp_path / "slits",
        povray.QUALITY_OPTIONS,
        executable,
        jobs=1,
    )
    assert len(run.rendered) == 12 and run.image.shape == (8, 12, 3)
    assert povray.STARTUP_TIMEOUT in caplog.text and "(retry 1 of 2)" in caplog.text


#: gdb commands that make the real POV-Ray lose its start-up race: after the main thread has
#: started its worker (the second thread it creates; the first handles signals), its next
#: pthread_mutex_lock called from POV-Ray's own code is the one in the timed wait of
#: ``vfeSession::Initialize``, after its check of the backend state; the main thread (only it,
#: non-stop mode) is held there 3.5 s, past the wait's deadline, which is 2 to 3 s ahead.
#: Then gdb detaches: POV-Ray runs to its end untraced. gdb 13 watching a many-threaded
#: process exit in non-stop mode on a loaded machine failed its own assertion
#: (``linux-nat.c:1849: internal-error: wait returned unexpected status 0x100``, gdb killed by
#: SIGABRT, 3 runs in 36 under 6 busy loops) or hung on POV-Ray's zombie (1 in 36); detached,
#: 0 in 40.
GDB_RACE = """\
set startup-with-shell off
set pagination off
set confirm off
set breakpoint pending on
set print thread-events off
set non-stop on
set $creates = 0
starti
break pthread_create if $_thread == 1
commands
  silent
  set $creates = $creates + 1
  continue
end
break pthread_mutex_lock if $_thread == 1 && $creates == 2 && *(unsigned long *)$sp < 0x700000000000
commands
  silent
  shell sleep 3.5
  delete
  detach
end
continue
"""

#: The first start of POV-Ray in the race test: POV-Ray under gdb (:data:`GDB_RACE`), as a
#: child subreaper, so that POV-Ray, orphaned when gdb detaches and exits, is reparented to
#: this process, which waits for it and exits with its status (gdb's own status says nothing
#: of POV-Ray's once it has detached). A watchdog kills gdb and POV-Ray after 90 s: a timeout of
#: ``povray.run`` would stop this process only, and its caller would still wait for the end of
#: the stderr pipe that they hold.
RACING = """\
import ctypes, os, signal, subprocess, sys

WATCHDOG_SECONDS = 90  # gdb stuck before it detaches: kill it and POV-Ray, and say so (a failure, not a hang)


def descendants(root):
    children = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as stat:
                    ppid = int(stat.read().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
            children.setdefault(ppid, []).append(int(entry))
    found, todo = [], [root]
    while todo:
        for child in children.get(todo.pop(), ()):
            found.append(child)
            todo.append(child)
    return found


def watchdog(signum, frame):
    for pid in descendants(os.getpid()):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    sys.exit(f"racing POV-Ray: gdb and POV-Ray had not finished after {WATCHDOG_SECONDS} s; killed")


libc = ctypes.CDLL("libc.so.6", use_errno=True)
if libc.prctl(36, 1, 0, 0, 0) != 0:  # PR_SET_CHILD_SUBREAPER
    sys.exit("racing POV-Ray: PR_SET_CHILD_SUBREAPER failed: " + os.strerror(ctypes.get_errno()))
signal.signal(signal.SIGALRM, watchdog)
signal.alarm(WATCHDOG_SECONDS)
with open(GDB_OUT, "w") as out:
    gdb = subprocess.Popen(["gdb", "-q", "-batch", "-x", GDB_SCRIPT, "--args", REAL, *sys.argv[1:]], stdout=out)
statuses = {}
while True:
    try:
        pid, status = os.wait()
    except ChildProcessError:
        break
    statuses[pid] = status
signal.alarm(0)
gdb_status = statuses.pop(gdb.pid, None)
if len(statuses) != 1:
    sys.exit(f"racing POV-Ray: expected POV-Ray's status after gdb detached, got {statuses} (gdb {gdb_status})")
(status,) = statuses.values()
code = os.waitstatus_to_exitcode(status)
if code < 0:  # killed by a signal: die of the same one (Python starts with SIGPIPE and SIGXFSZ ignored)
    signal.signal(-code, signal.SIG_DFL)
    os.kill(os.getpid(), -code)
    sys.exit(128 - code)
sys.exit(code)
"""


@pytest.mark.skipif(shutil.which("gdb") is None, reason="needs gdb to hold POV-Ray's main thread")
def test_the_real_povray_losing_its_start_up_race_is_run_again(tmp_path, caplog):
    """The first start is the real POV-Ray under gdb, losing the race: its own words, then the retry renders."""
    real = povray.find_povray()
    (tmp_path / "race.gdb").write_text(GDB_RACE)
    names = f"GDB_OUT, GDB_SCRIPT, REAL = {str(tmp_path / 'gdb.out')!r}, {str(tmp_path / 'race.gdb')!r}, {real!r}\n"
    (tmp_path / "racing.py").write_text(names + RACING)
    executable = _script(
        tmp_path / "povray",
        f"""
        [ "$1" = --version ] && exec {real} --version
        if [ ! -e {tmp_path}/raced ]; then
          touch {tmp_path}/raced
          exec {sys.executable} {tmp_path}/racing.py "$@"
        fi
        exec {real} "$@"
        """,
    )
    (tmp_path / "scene.pov").write_text(SCENE)
    povray.run(str(executable), tmp_path, "scene.pov", "out.png", 8, 6)  # racing.py's watchdog bounds the first start
    assert povray.read_png16(tmp_path / "out.png").shape == (6, 8, 3)
    assert f'POV-Ray did not start ("{povray.STARTUP_TIMEOUT}")' in caplog.text, (tmp_path / "gdb.out").read_text()


@pytest.mark.parametrize("memory_mib", [256, 320])
def test_a_trivial_scene_renders_under_a_small_memory_limit(tmp_path, memory_mib):
    """256 MiB is the smallest ``scene.sandbox.memory_mib``. With glibc's default arenas a trivial
    scene failed there 10 times in 10 (``Attempt to free NULL pointer``, ``Uncategorized error``) and
    at 320 MiB POV-Ray died creating its render threads (``thread_resource_error``, SIGABRT)."""
    (tmp_path / "scene").mkdir()
    (tmp_path / "scene" / "scene.pov").write_text(SCENE)
    box = sandbox.Sandbox(read=(tmp_path / "scene",), limits=sandbox.Limits(60, 60, memory_mib))
    povray.run(povray.find_povray(), tmp_path / "scene", "scene.pov", "out.png", 16, 12, ("-A",), sandbox=box)
    assert povray.read_png16(tmp_path / "scene" / "out.png").shape == (12, 16, 3)


def test_every_sandboxed_run_has_one_malloc_arena(tmp_path):
    box = sandbox.Sandbox(read=(), limits=LIMITS)
    confined = box.command(["/usr/bin/povray", "+Iscene.pov"], tmp_path)
    assert confined[confined.index("MALLOC_ARENA_MAX") - 1 : confined.index("MALLOC_ARENA_MAX") + 2] == [
        "--setenv",
        "MALLOC_ARENA_MAX",
        "1",
    ]
    unconfined = sandbox.Sandbox(read=(), limits=LIMITS, confine=False).command(["/usr/bin/povray"], tmp_path)
    assert "MALLOC_ARENA_MAX=1" in unconfined and unconfined.index("MALLOC_ARENA_MAX=1") < unconfined.index(
        "/usr/bin/povray"
    )

"""``steer-env simulate`` writes a plot and rejects bad options clearly."""

import subprocess
import sys

import pytest

from experiments.cli import main


def test_simulate_writes_png(tmp_path, capsys):
    out = tmp_path / "run.png"
    assert main(["simulate", "--out", str(out), "--freeplay-rad", "0.05"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "Jw =" in capsys.readouterr().out
    assert not list(tmp_path.glob(".*"))  # no temp file left behind


@pytest.mark.parametrize("args, msg", [
    (["--speed-kmh", "500"], "speed_kmh"),
    (["--freeplay-rad", "-1"], "freeplay_rad"),
    (["--friction-nm", "nan"], "friction_nm"),
])
def test_bad_options_exit_2_with_the_field(tmp_path, args, msg):
    proc = subprocess.run(
        [sys.executable, "-m", "experiments.cli", "simulate", "--out", str(tmp_path / "x.png"),
         *args], capture_output=True, text=True)
    assert proc.returncode == 2
    assert msg in proc.stderr
    assert not (tmp_path / "x.png").exists()


def test_every_subcommand_has_help():
    from experiments.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name in sub.choices:
        with pytest.raises(SystemExit) as exc:
            main([name, "--help"])
        assert exc.value.code == 0


def test_commands_table_is_what_the_modules_register():
    from experiments.cli import COMMANDS, build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    assert list(sub.choices) == list(COMMANDS)
    for name in COMMANDS:
        one = next(a for a in build_parser(name)._actions if a.dest == "command")
        assert name in one.choices


def test_a_command_line_imports_its_own_command_module_only():
    """... and the command modules' shared one, ``experiments.cli.common``, light itself."""
    code = ("import sys; from experiments.cli import main\n"
            "try:\n    main(['optimise', '--help'])\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in sys.modules\n"
            "             if m.startswith(('experiments.cli.', 'baselines'))\n"
            "             and m != 'experiments.cli.common'))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    assert proc.stdout.strip().splitlines()[-1] == "['experiments.cli.optimise']"


def test_unusable_output_paths_exit_2_naming_the_path(tmp_path, capsys):
    a_file = tmp_path / "file.txt"
    a_file.write_text("keep")
    for out, words in (("", "output path is empty"),
                       (str(tmp_path), f"output path {str(tmp_path)!r} is a directory"),
                       (str(a_file / "x.png"), f"{str(a_file)!r} is not a folder")):
        with pytest.raises(SystemExit) as exc:
            main(["simulate", "--out", out])
        assert exc.value.code == 2
        assert words in capsys.readouterr().err
    assert a_file.read_text() == "keep" and sorted(tmp_path.iterdir()) == [a_file]


def test_corridor_length_is_for_the_overtaking_track_only(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["optimise", "--track", "iso3888-2", "--corridor-m", "50", "--out-dir",
              str(tmp_path)])
    assert exc.value.code == 2
    assert "--corridor-m is for --track overtaking only, not 'iso3888-2'" in (
        capsys.readouterr().err)
    assert not list(tmp_path.iterdir())

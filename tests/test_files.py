"""User files: MJCF inputs stay in their folder and must be MJCF; policies run only under their own
variant; broken policy files and scenes give one-line errors naming the file."""

import os
import shutil

import pytest

from panodp_mjx import cli, mjcf_input
from panodp_mjx.policy import checkpoint
from panodp_mjx.sim import mjcf_io
from panodp_mjx.controllers import make
from panodp_mjx.errors import ConfigError, FileFormatError, SceneError
from panodp_mjx.policy.controller import shipped_policy_dir

ROCK = '<mujoco><worldbody><geom name="rock" type="sphere" size="0.5" pos="0 0 2"/></worldbody></mujoco>'


def _include(path, target):
    path.write_text(f'<mujoco><include file="{target}"/></mujoco>')
    return str(path)


@pytest.fixture
def folders(tmp_path):
    (tmp_path / "scene" / "parts").mkdir(parents=True)
    (tmp_path / "other").mkdir()
    (tmp_path / "scene" / "parts" / "rock.xml").write_text(ROCK)
    (tmp_path / "other" / "rock.xml").write_text(ROCK)
    return tmp_path


def test_includes_inside_the_folder_are_read(folders):
    obs = mjcf_io.load_obstacles_xml(_include(folders / "scene" / "obs.xml", "parts/rock.xml"))
    assert [o.name for o in obs] == ["user_rock"]


@pytest.mark.parametrize("target", ["../other/rock.xml", "ABS", "/etc/passwd", "parts/../../other/rock.xml",
                                    "link/rock.xml"])
def test_includes_leaving_the_folder_are_refused(folders, target):
    os.symlink(folders / "other", folders / "scene" / "link")
    target = str(folders / "other" / "rock.xml") if target == "ABS" else target
    path = _include(folders / "scene" / "obs.xml", target)
    with pytest.raises(SceneError, match=r"obs.xml: <include file=.*> points outside the obstacle file's folder"
                                         r".*--allow-outside-includes"):
        mjcf_io.load_obstacles_xml(path)


def test_outside_includes_are_read_when_explicitly_allowed(folders):
    path = _include(folders / "scene" / "obs.xml", "../other/rock.xml")
    assert len(mjcf_io.load_obstacles_xml(mjcf_input.allow_outside(path))) == 1


def test_mesh_and_compiler_paths_are_checked_too(folders):
    f = folders / "scene" / "m.xml"
    f.write_text('<mujoco><compiler meshdir="/usr/share"/><worldbody/></mujoco>')
    with pytest.raises(SceneError, match='<compiler meshdir="/usr/share"> points outside'):
        mjcf_input.check_file(str(f))
    f.write_text('<mujoco><asset><mesh name="m" file="../../m.stl"/></asset><worldbody/></mujoco>')
    with pytest.raises(SceneError, match='<mesh file="../../m.stl"> points outside'):
        mjcf_input.check_file(str(f))


@pytest.mark.parametrize("text, message", [
    ("", "empty file; expected an MJCF model"),
    ("  \n", "empty file; expected an MJCF model"),
    ('<robot name="r"><link name="base"/></robot>', r"root element <robot> \(a URDF robot\); expected an MJCF"),
    ("<html><body>404</body></html>", r"root element <html> \(an HTML page\); expected an MJCF"),
    ("<!DOCTYPE html><html><body><br></body></html>", "not XML"),
    ("root:x:0:0:root:/root:/bin/bash\n", "not XML"),
])
def test_non_mjcf_input_is_refused_with_what_was_expected(tmp_path, text, message):
    f = tmp_path / "in.xml"
    f.write_text(text)
    with pytest.raises(SceneError, match=message):
        mjcf_io.load_obstacles_xml(str(f))


def test_cli_refuses_bad_obstacle_files_in_one_line_before_work(folders, capsys):
    path = _include(folders / "scene" / "obs.xml", "../other/rock.xml")
    out = folders / "s.xml"
    assert cli.main(["scene", "--obstacles", path, "--out", str(out), "--agents", "2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "points outside" in err and not out.exists()
    assert cli.main(["scene", "--obstacles", path, "--out", str(out), "--agents", "2",
                     "--allow-outside-includes"]) == 0
    assert out.exists() and "user_rock" in out.read_text()


@pytest.mark.parametrize("controller, other", [("panodp", "dpd"), ("dpd", "panodp"), ("no_gru", "panodp"),
                                               ("panodp", "concat_mlp")])
def test_a_policy_runs_only_under_its_own_variant(controller, other):
    with pytest.raises(ConfigError, match=f"holds a '{other}' policy .*meta.json: variant.*not '{controller}'; "
                                          f"run it with --controller {other}"):
        make(controller, checkpoint=shipped_policy_dir(other))


def test_broken_policy_files_name_the_file(tmp_path, capsys):
    bad = tmp_path / "p"
    shutil.copytree(shipped_policy_dir("panodp"), bad)
    with open(bad / checkpoint.POLICY_FILE, "r+b") as f:
        f.truncate(1000)
    with pytest.raises(FileFormatError, match=r"p/params.msgpack: not weights of this policy"):
        make("panodp", checkpoint=str(bad))
    (bad / checkpoint.META_FILE).write_text('{"variant": "panodp", "policy": ')
    with pytest.raises(FileFormatError, match=r"p/meta.json: not valid JSON"):
        make("panodp", checkpoint=str(bad))
    (bad / checkpoint.META_FILE).write_text('{"variant": "panodp"}')
    with pytest.raises(FileFormatError, match=r"p/meta.json: no 'policy' mapping"):
        make("panodp", checkpoint=str(bad))
    assert cli.main(["eval", "--controller", "panodp", "--checkpoint", str(bad), "--agents", "2", "--maps", "1",
                     "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("panodp eval: error: ") and err.count("\n") == 1 and "meta.json" in err


def test_scene_with_a_fake_drone_body_is_refused_by_name(tmp_path, capsys):
    out = tmp_path / "s.xml"
    assert cli.main(["scene", "--agents", "2", "--density", "0", "--out", str(out)]) == 0
    text = out.read_text().replace("<worldbody>", '<worldbody><body name="drone_2"><geom size="0.1"/></body>', 1)
    out.write_text(text)
    assert cli.main(["depth", "--scene", str(out), "--out", str(tmp_path / "d.npz")]) == 2
    err = capsys.readouterr().err
    assert "s.xml: body 'drone_2' is named like a drone but lacks geom drone_2_proxy" in err
    assert err.count("\n") == 1


@pytest.mark.parametrize("argv, message", [
    (["render", "--out", "OUT/x.txt"], "--out OUT/x.txt: the file name must end in .mp4 / .mov"),
    (["render", "--agents", "2"], "--out is required unless --save-trajectory is given"),
    (["render", "--save-trajectory", "OUT/t.json"], "the file name must end in .npz"),
    (["eval", "--controller", "goal", "--json", "OUT/folder.json"], "is a folder; give a file name"),
    (["eval", "--controller", "goal", "--json", "OUT/file.txt/r.json"], "file.txt is a file, not a folder"),
    (["scene", "--out", "OUT/s.obj"], "must end in .xml"),
    (["depth", "--scene", "OUT/none.xml", "--out", "OUT/d.png"], "must end in .npz"),
])
def test_outputs_are_checked_before_any_work(tmp_path, argv, message, capsys):
    (tmp_path / "folder.json").mkdir()
    (tmp_path / "file.txt").write_text("x")
    argv = [x.replace("OUT", str(tmp_path)) for x in argv]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert message.replace("OUT", str(tmp_path)) in err and err.count("\n") == 1


def test_corrupt_trajectory_file_is_a_one_line_error(tmp_path, capsys):
    bad = tmp_path / "t.npz"
    bad.write_bytes(b"PK\x03\x04 truncated")
    assert cli.main(["render", "--agents", "2", "--trajectory", str(bad), "--out", str(tmp_path / "f.png")]) == 2
    err = capsys.readouterr().err
    assert f"--trajectory {bad}: not a readable .npz file" in err and err.count("\n") == 1


def test_a_full_disk_and_a_file_as_output_folder_are_refused_before_work(tmp_path, monkeypatch, capsys):
    (tmp_path / "f").write_text("x")
    assert cli.main(["bench", "stress", "--out", str(tmp_path / "f")]) == 2
    assert "--out " + str(tmp_path / "f") + ": is a file; give a folder" in capsys.readouterr().err
    real = shutil.disk_usage
    monkeypatch.setattr(shutil, "disk_usage", lambda p: real(p)._replace(free=1000))
    assert cli.main(["eval", "--controller", "goal", "--json", str(tmp_path / "r.json")]) == 2
    assert "only 1000 bytes free on the disk" in capsys.readouterr().err

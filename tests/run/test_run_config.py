"""``mvcap run --config``: the README's full example file, the nested RunConfig and flags over the file."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import pytest
import yaml
from conftest import run_cli

from mvcap.detect.stage import DetectConfig
from mvcap.errors import MvcapInputError
from mvcap.fit.refine import RefineConfig
from mvcap.geometry.triangulation import TriangulationConfig
from mvcap.run.keys import Fingerprints, cache_keys
from mvcap.run.config import RunConfig
from mvcap.run.sections import EstimatorSettings, FitSettings, SyncSettings

ROOT = Path(__file__).resolve().parents[2]


def readme_config() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    m = re.search(r"<!-- run-config -->\n```yaml\n(.*?)```\n<!-- /run-config -->", text, re.S)
    assert m, "README.md has no run config example between <!-- run-config --> markers"
    return m.group(1)


def test_the_readme_example_is_every_default_and_round_trips():
    data = yaml.safe_load(readme_config())
    config = RunConfig.from_mapping(data, "README.md")
    videos = tuple(Path(f"samples/synth4/cam0{i}.mp4") for i in range(1, 5))
    assert config == RunConfig(calib=Path("samples/synth4/rig.yaml"), out=Path("trial01"), videos=videos)
    assert config.to_mapping() == data  # the README states every key, with the defaults of the classes


def test_a_number_for_a_text_setting_is_its_text():
    data = yaml.safe_load(readme_config())
    data["person"] = 1  # YAML reads `person: 1` as a number
    assert RunConfig.from_mapping(data, "run.yaml").person == "1"


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda d: d.update(colour="red"), r"unknown section\(s\) colour"),
        (lambda d: d["fit"].update(iteratons=3), r"section 'fit': unknown key\(s\) iteratons"),
        (
            lambda d: d["estimator"].update(batch_size="many"),
            r"section 'estimator': key 'batch_size' = 'many' \(expected a whole number \(int\)\)",
        ),
        (lambda d: d.pop("calib"), r"no calibration"),
        (lambda d: d.pop("out"), r"run.yaml: no run folder \(give 'out: FOLDER'"),  # issue 26: a TypeError before
    ],
)
def test_a_bad_file_names_the_key(edit, message):
    data = yaml.safe_load(readme_config())
    edit(data)
    with pytest.raises(MvcapInputError, match=message):
        RunConfig.from_mapping(data, "run.yaml")


def test_a_bad_file_exits_2_naming_file_and_key(tmp_path, capsys):
    path = tmp_path / "run.yaml"
    path.write_text(readme_config().replace("max_gap: 10", "max_gapp: 10"))
    code, _, err = run_cli(["run", "--config", path], capsys)
    assert code == 2 and "run.yaml, section 'triangulate': unknown key(s) max_gapp" in err


@pytest.mark.slow
def test_the_readme_example_runs_end_to_end_with_flags_over_the_file(tmp_path, capsys, monkeypatch):
    """The README's file, unchanged, runs the bundled sample; -o and --export given on the command line win."""
    monkeypatch.chdir(ROOT)  # the example's paths are relative to the repository root
    path = tmp_path / "run.yaml"
    path.write_text(readme_config())
    out = tmp_path / "trial"
    code, _, err = run_cli(["run", "--config", path, "-o", out, "--export", "npz,trc", "--json"], capsys)
    assert code == 0, err
    manifest = json.loads((out / "run.json").read_text())
    expected = yaml.safe_load(readme_config())
    expected.update(out=str(out), exports=["npz", "trc"])
    assert manifest["config"] == expected
    assert all(s["status"] == "done" for s in manifest["stages"].values())
    assert (out / "keypoints.trc").is_file() and not (out / "body.glb").exists()


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: SyncSettings(fps=0), r"--fps 0 \(sync.fps\): expected a positive frame rate"),
        (lambda: SyncSettings(offsets={"cam1": "soon"}), r"--offset cam1=soon \(sync.offsets\)"),
        (lambda: DetectConfig(max_people=0), r"detect.max_people \(--max-people\) = 0: expected a whole number >= 1"),
        (
            lambda: DetectConfig(min_person_height=1.5),
            r"detect.min_person_height = 1.5: expected a number > 0 and <= 1",
        ),
        (lambda: TriangulationConfig(min_views=1), r"triangulate.min_views = 1: expected a whole number >= 2"),
        (lambda: RefineConfig(iterations=-1), r"fit.iterations = -1"),
        (lambda: RefineConfig(optimizer="sgd"), r"fit.optimizer = 'sgd': expected lbfgs or adam"),
        (
            lambda: FitSettings(filter="kalman"),
            r"--filter kalman \(fit.filter\): expected one of none, butterworth, one-euro",
        ),
        (lambda: FitSettings(up="sideways"), r"--up sideways \(fit.up\)"),
        (
            lambda: RunConfig(calib=Path("c"), out=Path("o"), videos=(Path("v"),), person="bob"),
            r"--person bob \(person\)",
        ),
        (
            lambda: RunConfig(calib=Path("c"), out=Path("o"), videos=(Path("v"),), exports=("npz", "fbx")),
            r"--export fbx \(exports\)",
        ),
        (lambda: RunConfig(calib=Path("c"), out=Path("o")), r"no videos given"),
        (
            lambda: RunConfig(
                calib=Path("c"),
                out=Path("o"),
                videos=(Path("v"),),
                estimator=EstimatorSettings(weights="none", only=True),
            ),
            r"estimator.only",
        ),
        (
            lambda: RunConfig(calib=Path("c"), out=Path("o"), videos=(Path("v"),), until="render"),
            r"--until render \(until\): expected one of inputs",
        ),
        (
            lambda: RunConfig(calib=Path("c"), out=Path("o"), videos=(Path("v"),), units="km"),
            r"--units km \(units\): unknown unit",
        ),
    ],
)
def test_each_section_checks_itself_naming_the_field(make, message):
    with pytest.raises(MvcapInputError, match=message):
        make()


def test_a_bad_value_in_the_file_names_file_section_and_field():
    data = yaml.safe_load(readme_config())
    data["fit"]["iterations"] = -2
    with pytest.raises(MvcapInputError, match=r"run.yaml, section 'fit': fit.iterations = -2"):
        RunConfig.from_mapping(data, "run.yaml")
    data = yaml.safe_load(readme_config())
    data["detect"]["max_people"] = 0
    with pytest.raises(MvcapInputError, match=r"run.yaml, section 'detect': detect.max_people \(--max-people\) = 0"):
        RunConfig.from_mapping(data, "run.yaml")


def _keys(**changes):
    config = replace(
        RunConfig(calib=Path("rig.yaml"), out=Path("out"), videos=(Path("cam1.mp4"), Path("cam2.mp4"))), **changes
    )
    return cache_keys(
        config, Fingerprints({"calibration": "c" * 64, "video:cam1": "1" * 64, "video:cam2": "2" * 64}, body="b" * 64)
    )


def test_cache_keys_derive_from_the_config_and_keep_earlier_runs_cached():
    keys = _keys()
    # inputs: the key the pipeline computed before the config was nested (45169e2), so a run made then keeps its inputs;
    # the triangulation's and the fit's keys are those of the person detector rerun every 30 frames and the fit's 100
    # iterations (issue 12, part 3), which earlier detections and fits are redone for once
    assert (keys.inputs, keys.triangulate, keys.fit) == GOLDEN_KEYS
    tri = _keys(triangulate=TriangulationConfig(max_gap=3))
    assert (tri.inputs, tri.sync, tri.detect) == (keys.inputs, keys.sync, keys.detect)  # nothing upstream is redone
    assert (
        tri.triangulate != keys.triangulate and tri.fit != keys.fit and tri.export != keys.export
    )  # everything downstream is
    fit = _keys(fit=FitSettings(filter="one-euro"))
    assert fit.triangulate == keys.triangulate and fit.fit != keys.fit
    assert _keys(exports=("npz", "trc")).export != keys.export and _keys(exports=("npz", "trc")).fit == keys.fit
    assert _keys(until="triangulate").fit == keys.fit  # where the run stops is no setting of a stage
    unkeyed = cache_keys(RunConfig(calib=Path("rig.yaml"), out=Path("o"), videos=(Path("cam1.mp4"),)), Fingerprints({}))
    assert unkeyed.fit is None and unkeyed.export is None


#: (inputs, triangulate, fit) keys of ``_keys()``: inputs by the formulas of the pipeline before the config was nested (45169e2),
#: triangulate and fit those of the defaults since issue 12, part 3 (the detector's redetect_every 30, the fit's 100 iterations)
GOLDEN_KEYS = (
    "ac545ba3367184ebb9685b52cf276ed9a0969f96a1f72a9877552b6782d05ba8",
    "146985624a6e1ae81392baaafd12d377a140076cc4de4a74b9bb02e852523537",
    "cac694610c5c26af4259c95cbcc98aecedd8a053bb62054138921821dc53e67f",
)


#: (inputs, detect, fit) keys of ``_keys()`` with one setting off its default, as mvcap.pipeline computed them before
#: issue 27 moved the keys to mvcap.run.keys: a run made then is still found fresh
GOLDEN_OFF_DEFAULT = {
    "units": (
        "c25ca5d5cab1a53d1177dd484bd640fc8f9e4f58385508d4a35d68d189da4b80",
        "598f57d5ec57dd83fa2fad87c6a2a8bb2c8ad54f884186c168a326dda8651895",
        "77ce951d189a647a28b20894673556a10fd883217e1bc612c2a03138652f5c7a",
    ),
    "up": (
        "ac545ba3367184ebb9685b52cf276ed9a0969f96a1f72a9877552b6782d05ba8",
        "952983bbbed4baeb0647c9e500ab21b7deacf5735d0e8d67e8c8fade010e8afc",
        "27ebe357ede5e9b71426d0713021d5b5af2c9bcb4bc1c5aa8d2b08c91a3b1f85",
    ),
    "estimator": (
        "ac545ba3367184ebb9685b52cf276ed9a0969f96a1f72a9877552b6782d05ba8",
        "952983bbbed4baeb0647c9e500ab21b7deacf5735d0e8d67e8c8fade010e8afc",
        "0ea445b7ad410f586577d26eaa04fa69cc349ea26ef5007c15fd5c324165c36d",
    ),
    "keypoints": (
        "ac545ba3367184ebb9685b52cf276ed9a0969f96a1f72a9877552b6782d05ba8",
        "8adda2e641173b450345b8f753a9b5c1e11f8a4fbd5ae0713a90c6d77931e095",
        "ceca30129cde2a74d2e081b8072dc8907a474c57dcfba7a35b4bc2faf60e6426",
    ),
}


@pytest.mark.parametrize(
    "case, changes, estimator",
    [
        ("units", {"units": "mm"}, None),
        ("up", {"fit": FitSettings(up="-y")}, None),
        ("estimator", {"estimator": EstimatorSettings(bf16=True, only=True)}, "e" * 64),
        ("keypoints", {"keypoints": Path("kp"), "person": "1"}, None),
    ],
)
def test_cache_keys_of_settings_off_their_defaults_are_those_of_earlier_runs(case, changes, estimator):
    config = replace(
        RunConfig(calib=Path("rig.yaml"), out=Path("out"), videos=(Path("cam1.mp4"), Path("cam2.mp4"))), **changes
    )
    prints = Fingerprints(
        {"calibration": "c" * 64, "video:cam1": "1" * 64, "video:cam2": "2" * 64}, body="b" * 64, estimator=estimator
    )
    keys = cache_keys(config, prints)
    assert (keys.inputs, keys.detect, keys.fit) == GOLDEN_OFF_DEFAULT[case]


BILLION_LAUGHS = """\
calib: rig.yaml
out: out
keypoints: kp
detect:
  max_people:
    - &a [lol, lol, lol, lol, lol, lol, lol, lol, lol]
    - &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]
    - &c [*b, *b, *b, *b, *b, *b, *b, *b, *b]
    - &d [*c, *c, *c, *c, *c, *c, *c, *c, *c]
    - &e [*d, *d, *d, *d, *d, *d, *d, *d, *d]
    - &f [*e, *e, *e, *e, *e, *e, *e, *e, *e]
    - &g [*f, *f, *f, *f, *f, *f, *f, *f, *f]
    - &h [*g, *g, *g, *g, *g, *g, *g, *g, *g]
    - &i [*h, *h, *h, *h, *h, *h, *h, *h, *h]
"""


def test_a_config_whose_aliases_expand_without_bound_exits_2(tmp_path):
    """issue 26: the 'billion laughs' file (a few hundred bytes, 9**9 values once expanded) took more than 3 GB and never
    answered: the type error formatted the whole expanded value. Run under a 1.5 GB address-space limit, so the old
    code fails here (MemoryError, an internal error) instead of taking the machine."""
    import subprocess
    import sys

    path = tmp_path / "laughs.yaml"
    path.write_text(BILLION_LAUGHS)
    code = (
        "import resource, sys\n"
        "resource.setrlimit(resource.RLIMIT_AS, (1536 << 20, 1536 << 20))\n"
        "from mvcap.cli.main import entry\n"
        "entry(['run', '--config', sys.argv[1]])\n"
    )
    proc = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert (
        f"{path}: its aliases (*name) expand to more than 10000 values" in proc.stderr
        and "Traceback" not in proc.stderr
    )


def test_an_alias_to_itself_is_refused(tmp_path):
    from mvcap.io.config import read_yaml_mapping

    path = tmp_path / "loop.yaml"
    path.write_text("calib: rig.yaml\nvideos: &v [a.mp4, *v]\n")
    with pytest.raises(MvcapInputError, match="loop.yaml: its aliases"):
        read_yaml_mapping(path, "run config")


def test_aliases_within_the_bound_are_read(tmp_path):
    path = tmp_path / "run.yaml"
    path.write_text(
        "calib: rig.yaml\nout: o\nvideos: &v [a.mp4, b.mp4]\nmapping: {}\nfit: &fit {refine: false, filter: none}\n"
    )
    from mvcap.io.config import read_yaml_mapping

    data = read_yaml_mapping(path, "run config")
    assert RunConfig.from_mapping(data, str(path)).fit.refine is False and data["videos"] == ["a.mp4", "b.mp4"]


@pytest.mark.parametrize(
    "text, message",
    [
        ("calib: [1, 2]\n", "key 'calib' = [1, 2] (expected a path (text))"),
        (
            "calib: rig.yaml\nvideos: [a.mp4]\nmapping: {cam01: [1, 2]}\n",
            "key 'mapping' = {'cam01': [1, 2]} (expected a mapping (keys: text (str); values: text (str)))",
        ),
        ("calib: rig.yaml\nkeypoints: {a: 1}\n", "key 'keypoints' = {'a': 1} (expected a path (text) or null)"),
        (
            "calib: rig.yaml\nkeypoints: kp\nsync: {fps: [30]}\n",
            "section 'sync': key 'fps' = [30] (expected a number (float) or null)",
        ),
        (
            "calib: rig.yaml\nkeypoints: kp\nfit: {body_model: {path: x}}\n",
            "section 'fit': key 'body_model' = {'path': 'x'} (expected a path (text) or null)",
        ),
        (
            "calib: rig.yaml\nkeypoints: kp\nestimator: {device: [cuda]}\n",
            "section 'estimator': key 'device' = ['cuda'] (expected text (str))",
        ),
    ],
)
def test_a_value_of_the_wrong_type_exits_2_naming_file_field_and_type(tmp_path, capsys, text, message):
    """issue 26: these were internal errors (Path([1, 2]), a list for a camera's video)."""
    path = tmp_path / "run.yaml"
    path.write_text(text)
    code, _, err = run_cli(["run", "--config", path, "-o", tmp_path / "out"], capsys)
    assert code == 2 and f"{path}" in err and message in " ".join(err.split()) and "Traceback" not in err, err
    assert not (tmp_path / "out").exists()


def test_a_long_value_is_quoted_cut_short(tmp_path):
    with pytest.raises(MvcapInputError) as e:
        RunConfig.from_mapping({"calib": "rig.yaml", "keypoints": "kp", "person": list(range(100_000))}, "run.yaml")
    assert "key 'person' = [0, 1, 2" in str(e.value) and len(str(e.value)) < 200

"""envs.make / envs.from_checkpoint, the shipped policies (cpgrl_jax.pretrained) and the packaging of both."""

import filecmp
import pathlib
import tomllib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cpgrl_jax import envs, pretrained
from cpgrl_jax.envs.flat import FlatEnv, FlatEnvConfig
from cpgrl_jax.envs.gap import GapEnvConfig
from cpgrl_jax.robots import spec

REPO = pathlib.Path(__file__).resolve().parents[1]


# ----------------------------------------------------------------------------- envs.make


def test_make_config_applies_nested_overrides():
    cfg = envs.make_config("flat", robot="a1", cpg={"gait": "walk", "coupling_strength": 5.0},
                           command_range=[0.3, 1.0])
    assert isinstance(cfg, FlatEnvConfig) and cfg.robot == "a1" and cfg.command_range == (0.3, 1.0)
    assert (cfg.cpg.gait, cfg.cpg.coupling_strength, cfg.cpg.dt) == ("walk", 5.0, FlatEnvConfig().cpg.dt)
    assert envs.make_config("flat") == FlatEnvConfig()
    gap = envs.make_config("gap", observation="features", curriculum={"enabled": False},
                           episode_length=lambda n: n // 2)  # a callable gets the current value
    assert isinstance(gap, GapEnvConfig) and not gap.curriculum.enabled and gap.episode_length == 500
    assert gap.curriculum.step_up == GapEnvConfig().curriculum.step_up  # merged, not replaced
    base = envs.make_config("gap", robot="a1")
    assert envs.make_config("gap", base, observation="lidar").robot == "a1"


@pytest.mark.parametrize("call, message", [
    (lambda: envs.make_config("stairs"), "unknown env 'stairs'"),
    (lambda: envs.make_config("flat", robott="a1"), "has no field robott"),
    (lambda: envs.make_config("flat", cpg={"gaitt": "walk"}), "has no field cpg.gaitt"),
    (lambda: envs.make_config("flat", robot="spot"), "unknown robot"),
    (lambda: envs.make_config("gap", observation="radar"), "observation must be one of"),
    (lambda: envs.make_config("flat", GapEnvConfig()), "must be a FlatEnvConfig"),
])
def test_make_refuses_bad_names_and_values(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_env_names_and_classes():
    assert envs.ENV_NAMES == ("flat", "gap")
    assert envs.env_class("flat") is FlatEnv and envs.env_class("flat").env_name == "flat"
    assert envs.env_class("gap").env_name == "gap" and envs.config_class("gap") is GapEnvConfig


@pytest.mark.slow
def test_make_and_from_checkpoint_build_the_env(tiny_policy_path):
    env = envs.from_checkpoint(tiny_policy_path, cpg={"gait": "walk"})
    assert isinstance(env, FlatEnv) and env.config.cpg.gait == "walk" and env.config.robot == "go1"
    assert env.config.cpg.coupling_strength == FlatEnvConfig().cpg.coupling_strength  # the rest as stored
    assert envs.make("flat", robot="a1").config.robot == "a1"
    with pytest.raises(ValueError, match="holds a 'flat' policy, not a 'gap' one"):
        envs.from_checkpoint(tiny_policy_path, task="gap")
    with pytest.raises(FileNotFoundError):
        envs.from_checkpoint(tiny_policy_path.parent / "missing")


# ----------------------------------------------------------------------------- shipped policies


@pytest.mark.parametrize("name", sorted(pretrained.POLICIES))
def test_shipped_policy_is_a_small_copy_of_its_result(name):
    entry = pretrained.info(name)
    path = entry.path
    files = [p for p in path.rglob("*") if p.is_file()]
    assert sum(p.stat().st_size for p in files) < 3e6  # a few MB each: the wheel stays small
    from cpgrl_jax.training.checkpoint import load_metadata

    meta = load_metadata(path)
    assert (meta.env_name, meta.env_config["robot"]) == (entry.task, entry.robot)
    assert entry.samples is None or entry.samples >= meta.step  # all phases; the checkpoint counts its own only
    source = REPO / entry.source
    assert source.is_dir(), f"{entry.source} is gone from results/"
    for f in files:  # the very files of the result it stands for
        assert filecmp.cmp(f, source / f.relative_to(path), shallow=False), f


def test_resolve_names_and_paths(tmp_path):
    assert pretrained.resolve("go1_trot") == pretrained.POLICY_DIR / "go1_trot.orbax"
    assert pretrained.resolve(tmp_path) == tmp_path  # an existing path is itself
    assert pretrained.resolve("runs/nothing/policy") == pathlib.Path("runs/nothing/policy")
    with pytest.raises(ValueError, match="unknown pretrained policy 'go1_run'"):
        pretrained.info("go1_run")
    with pytest.raises(ValueError, match="unknown pretrained policy"):
        pretrained.load("go1_run")


@pytest.mark.slow
def test_load_gives_a_policy_that_fits_its_env():
    policy, env = pretrained.load("a1_gap_features")
    assert env.env_name == "gap" and env.config.robot == "a1" and env.config.observation == "features"
    assert not env.config.curriculum.enabled  # evaluations keep each episode's course
    action = policy(jnp.zeros(env.observation_size), jax.random.PRNGKey(0))
    assert action.shape == (env.action_size,) and bool(jnp.all(jnp.isfinite(action)))


def test_readme_table_lists_every_shipped_policy():
    readme = (REPO / "README.md").read_text()
    assert len(readme.encode()) <= 8192, "README.md is the front door: at most 8 KB (the record is results/README.md)"
    for name, entry in pretrained.POLICIES.items():
        assert f"`{name}`" in readme and entry.source.split("/")[1] in readme, name


# ----------------------------------------------------------------------------- packaging


def test_pyproject_lists_every_package():
    config = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(config["packages"])
    found = {".".join(p.parent.relative_to(REPO).parts) for top in ("cpgrl_jax", "experiments", "benchmarks")
             for p in (REPO / top).rglob("__init__.py")}
    data = {"cpgrl_jax.mjcf", "cpgrl_jax.mjcf.go1", "cpgrl_jax.mjcf.a1", "cpgrl_jax.pretrained.policies"}
    assert listed == found | data, "pyproject.toml [tool.setuptools] packages is out of date"
    assert config["package-dir"] == {"cpgrl_jax.mjcf": "mjcf"}
    assert {p.parent.name for p in (REPO / "mjcf").glob("*/*.xml")} == {"go1", "a1"}


def test_mjcf_is_found_in_a_checkout_and_in_an_installed_package(tmp_path, monkeypatch):
    assert spec.find_mjcf_dir() == REPO / "mjcf" == spec.MJCF_DIR  # a checkout: beside the package
    installed = tmp_path / "site-packages" / "cpgrl_jax"
    (installed / "mjcf" / "go1").mkdir(parents=True)
    monkeypatch.setattr(spec, "_PACKAGE_DIR", installed)
    assert spec.find_mjcf_dir() == installed / "mjcf"  # a wheel: package data inside the package
    monkeypatch.setattr(spec, "_PACKAGE_DIR", tmp_path / "broken" / "cpgrl_jax")
    assert spec.find_mjcf_dir() == tmp_path / "broken" / "cpgrl_jax" / "mjcf"  # neither: named when loading


def test_shipped_policies_are_package_data():
    config = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    globs = config["package-data"]["cpgrl_jax.pretrained.policies"]
    root = pretrained.POLICY_DIR
    matched = {p for g in globs for p in root.glob(g) if p.is_file()}
    assert matched == {p for p in root.rglob("*") if p.is_file()}  # every checkpoint file ships
    assert not any(p.name.isidentifier() for p in root.iterdir())  # data folders, not importable packages
    assert np.all([p.suffix == ".orbax" for p in root.iterdir()])

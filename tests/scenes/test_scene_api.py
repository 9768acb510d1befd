"""The library surface of ``scenes``: a light import that registers the Gymnasium ids,
real signatures, ``scenes.load`` and its errors, and the README's Environments snippets."""
import inspect
import re
import subprocess
import sys
from pathlib import Path

import pytest

import scenes
from modules.errors import UserError
from scenes.spec import preset_names

README = Path(__file__).resolve().parents[2] / "README.md"


def test_import_scenes_registers_gym_ids_without_loading_the_simulator():
    code = ("import sys, scenes, gymnasium; "
            "print(','.join(m for m in ('mujoco', 'dm_control') if m in sys.modules)); "
            "print(','.join(sorted(i for i in gymnasium.registry if i.startswith('walter/'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded, ids = out.stdout.splitlines()
    assert loaded == "", f"import scenes pulls in {loaded}"
    expected = {"walter/Sidewalk-v0"} | {f"walter/Sidewalk-{p}-v0" for p in preset_names()
                                         if p != "default"}
    assert set(ids.split(",")) == expected
    assert scenes.GYM_IDS["default"] == "walter/Sidewalk-v0"
    assert set(scenes.GYM_IDS) == set(preset_names()) == set(scenes.presets())


def test_gym_registration_names_an_entry_point_string():
    import gymnasium

    spec = gymnasium.spec("walter/Sidewalk-turns-v0")
    assert spec.entry_point == "scenes.gym_env:WalkwayGymEnv" and spec.kwargs == {"spec": "turns"}


@pytest.mark.parametrize("name, params", [
    ("make_env", ["spec", "seed", "task_config", "avatar_config", "active_modules"]),
    ("load", ["preset", "seed", "avatar_config", "active_modules", "task_options"])])
def test_entry_points_have_real_signatures_and_docstrings(name, params):
    fn = getattr(scenes, name)
    assert list(inspect.signature(fn).parameters) == params
    assert "composer.Environment" in inspect.getdoc(fn)


def test_load_builds_a_preset_with_task_options():
    env = scenes.load("small", seed=0, active_modules=("walkway",), episode_steps=3,
                      walkway_reward=2.0)
    ts = env.reset()
    rewards = [env.step(2).reward for _ in range(3)]
    assert rewards == [2.0, 2.0, 2.0] and ts.first() and env.task.steps == 3
    assert env.task.arena.spec.name == "small"
    env.close()


def test_load_rejects_unknown_presets_and_options_with_the_allowed_names():
    with pytest.raises(UserError, match="preset='nope'.*available presets: curved, default, small"):
        scenes.load("nope")
    with pytest.raises(UserError, match="episode_step=3: unknown; allowed: episode_steps"):
        scenes.load("small", episode_step=3)
    with pytest.raises(UserError, match="episode_steps=0"):
        scenes.load("small", episode_steps=0)


def _readme_environment_snippets() -> list[str]:
    """The python blocks of the "Environments" section: in docs/scenes.md once the README
    is split into pages, in README.md before."""
    for path in (README.parent / "docs" / "scenes.md", README):
        text = path.read_text() if path.exists() else ""
        level, section, fenced = 0, [], False
        for line in text.splitlines(keepends=True):
            fenced ^= line.startswith("```")
            head = None if fenced else re.match(r"(#+) (.*?)\s*$", line)
            if head and level and len(head.group(1)) <= level:
                break                      # the next section of the same or a higher level
            if head and head.group(2) == "Environments":
                level = len(head.group(1))
            if level:
                section.append(line)
        if level:
            return re.findall(r"```python\n(.*?)```", "".join(section), flags=re.S)
    raise AssertionError("no 'Environments' section in docs/scenes.md or README.md")


def test_readme_environment_snippets_run(capsys):
    snippets = _readme_environment_snippets()
    assert len(snippets) == 2  # dm_env, Gymnasium
    for code in snippets:
        exec(compile(code, str(README), "exec"), {})  # noqa: S102
    printed = capsys.readouterr().out.splitlines()
    assert len(printed) == 2 and all("'walkway':" in line for line in printed)

"""Gymnasium ids of the shipped robot scenarios, registered without importing MuJoCo.

``mjconsensus/Example1-v0`` and one ``mjconsensus/<Name>-v0`` per shipped scenario of robot arms
(the name in CamelCase). Gymnasium 1.x loads no plugin entry points, so they are registered by
``import mjconsensus`` (:func:`register_when_gymnasium_is_imported`): at once if Gymnasium is
imported already, else when it is (a finder on ``sys.meta_path`` that runs
:func:`register_envs` right after Gymnasium's own import, then steps aside), so that
``import mjconsensus`` itself never imports Gymnasium. Without importing it yourself:
``gymnasium.make("mjconsensus:mjconsensus/Example1-v0")`` (Gymnasium imports the module
named before the colon first).
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import sys
import tomllib
from importlib import resources

__all__ = ["register_envs", "env_ids", "register_when_gymnasium_is_imported"]

ENTRY_POINT = "mjconsensus.env.gym:make"


def _camel(name: str) -> str:
    return "".join(part[:1].upper() + part[1:] for part in name.replace("-", "_").split("_"))


def env_ids() -> dict[str, str]:
    """Gymnasium id -> shipped scenario name, for every shipped scenario of robot arms."""
    out = {}
    folder = resources.files("mjconsensus.scenarios.files")
    for p in sorted(folder.iterdir(), key=lambda p: p.name):
        if not p.name.endswith(".toml"):
            continue
        try:
            doc = tomllib.loads(p.read_text())
        except (OSError, tomllib.TOMLDecodeError):
            continue
        if doc.get("agent", {}).get("kind") == "robot":
            out[f"mjconsensus/{_camel(p.name[:-5])}-v0"] = p.name[:-5]
    return out


def register_envs() -> None:
    """Register the ids of :func:`env_ids` with Gymnasium (those already registered are left as they are)."""
    from gymnasium.envs.registration import register, registry

    for env_id, name in env_ids().items():
        if env_id not in registry:
            register(id=env_id, entry_point=ENTRY_POINT, kwargs={"scenario": name}, disable_env_checker=False)


class _AfterGymnasium(importlib.abc.MetaPathFinder):
    """Finds ``gymnasium`` as the path finder does, and registers the ids once its import is done."""

    def find_spec(self, name, path=None, target=None):
        if name != "gymnasium":
            return None
        sys.meta_path[:] = [f for f in sys.meta_path if f is not self]
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        original = spec.loader.exec_module

        def exec_module(module, original=original):
            original(module)
            register_envs()

        spec.loader.exec_module = exec_module  # type: ignore[method-assign]
        return spec


def register_when_gymnasium_is_imported() -> None:
    """Register now if Gymnasium is imported, else right after it is (see the module docstring)."""
    if "gymnasium.envs.registration" in sys.modules:
        register_envs()
    elif not any(isinstance(f, _AfterGymnasium) for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterGymnasium())

"""Gymnasium's MuJoCo locomotion models, loaded from the installed gymnasium package.

Reading the XML files from gymnasium itself (rather than keeping copies) guarantees that our
simulations use exactly the bodies, joints and solver options of the ``*-v5`` environments
we are checked against.
"""

from __future__ import annotations

import contextlib
import importlib.util
import warnings
from collections.abc import Iterator
from pathlib import Path

import mujoco


def asset_path(xml_file: str) -> Path:
    """Path of ``xml_file`` in gymnasium's ``envs/mujoco/assets`` folder (without importing it)."""
    spec = importlib.util.find_spec("gymnasium")
    if spec is None or spec.origin is None:
        raise ModuleNotFoundError("gymnasium (with its MuJoCo assets) is not installed")
    path = Path(spec.origin).parent / "envs" / "mujoco" / "assets" / xml_file
    if not path.is_file():
        raise FileNotFoundError(f"gymnasium has no MuJoCo asset {xml_file!r} ({path})")
    return path


@contextlib.contextmanager
def mujoco_warnings_to_python() -> Iterator[None]:
    """Route MuJoCo's warnings to :mod:`warnings` while the block runs.

    MuJoCo's default handler appends warnings (half_cheetah.xml's deprecated ``settotalmass``)
    to ``MUJOCO_LOG.TXT`` in the current directory, which litters the working tree.
    """
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(lambda message: warnings.warn(f"MuJoCo: {message}", stacklevel=2))
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous)


def load_model(xml_file: str) -> mujoco.MjModel:
    """Compile gymnasium's ``xml_file`` into an ``MjModel``."""
    with mujoco_warnings_to_python(), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the deprecation notice is gymnasium's, not ours
        return mujoco.MjModel.from_xml_path(str(asset_path(xml_file)))

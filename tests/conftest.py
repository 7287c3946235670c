import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

import duet_envs
from duet_envs.registration import ENV_IDS, TASKS

ALL_TASKS = list(TASKS)
ALL_IDS = [ENV_IDS[t] for t in ALL_TASKS]


def hold_action(env) -> np.ndarray:
    """An action holding both robots where they are, base still."""
    return env.hold_action()


@pytest.fixture(params=ALL_TASKS)
def task_name(request):
    return request.param


@pytest.fixture
def env(task_name):
    e = duet_envs.make(task_name)
    yield e
    e.close()

import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SHARED = ROOT.parent / "shared"
sys.path.insert(0, str(Path(__file__).resolve().parent))


def example_robot_data_urdf(relative: str) -> Path:
    """A URDF of the example-robot-data package (a declared dependency: absent is a failure)."""
    for key in ("purelib", "platlib"):
        robots = Path(sysconfig.get_paths()[key]) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if (robots / relative).is_file():
            return robots / relative
    pytest.fail(f"example-robot-data does not provide {relative}")


@pytest.fixture(scope="session")
def hand():
    import handdyn

    return handdyn.load_hand()

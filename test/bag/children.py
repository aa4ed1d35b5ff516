"""Child processes of the multi-process bag tests: the recorder node and the sample publisher."""
from pathlib import Path
import sys
from test.bag.samples import TOPICS

from platoon_ros.bag.errors import BagError
from platoon_ros.bag.reader import BagReader

PUBLISHER = Path(__file__).with_name('publisher_child.py')
REPO = Path(__file__).resolve().parents[2]


def start_recorder(group, bag: Path, *params: str, name: str = 'recorder'):
    """
    Start the recorder node writing ``bag``.

    Discovery every 0.1 s, chunks flushed every 0.1 s, plus ROS parameters ``params`` given as
    ``'name:=value'``.
    """
    return group.start_python(
        name, '-m', 'platoon_ros.nodes.recorder', '--ros-args',
        '-p', f'output_dir:={bag}', '-p', 'discovery_period_s:=0.1',
        '-p', 'chunk_interval_s:=0.1', *(arg for p in params for arg in ('-p', p)))


def start_publisher(group, count: int, rate: float, topics=tuple(TOPICS)):
    """Start publisher_child.py: ``count`` rounds at ``rate`` Hz on ``topics``."""
    # The child imports test.bag.samples: run it with the repository root on its path.
    return group.start(
        'publisher', [sys.executable, str(PUBLISHER), '--count', str(count), '--rate', str(rate),
                      '--topics', *topics], env={'PYTHONPATH': str(REPO)})


def recorded_so_far(bag: Path) -> int:
    """Messages readable from the bag on disk right now (0 before the first chunk)."""
    try:
        return BagReader(bag).message_count
    except BagError:
        return 0

"""``platoon play`` argument handling (the playback itself is in test_record_play.py)."""
import argparse

from platoon_ros.cli import play
from platoon_ros.cli.common import CliError
import pytest


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog='platoon')
    play.add_parser(parser.add_subparsers())
    return parser.parse_args(['play', *argv])


def test_defaults_and_options():
    args = parse('bag')
    assert (args.rate, args.clock, args.topics, args.loop, args.start_offset) == (
        1.0, 0.0, None, False, 0.0)
    args = parse('bag', '--rate', '2', '--topics', '/a', '/b', '--loop', '--clock')
    assert (args.rate, args.clock, args.topics, args.loop) == (2.0, 100.0, ['/a', '/b'], True)
    assert parse('bag', '--clock', '25').clock == 25.0


def test_remaps():
    assert play.parse_remaps(['/a:=/b', '/c:=/d']) == {'/a': '/b', '/c': '/d'}
    with pytest.raises(CliError, match='FROM:=TO'):
        play.parse_remaps(['/a=/b'])


def test_not_a_bag_is_a_cli_error(tmp_path):
    with pytest.raises(CliError, match='no such bag'):
        play.run(parse(str(tmp_path / 'missing')))

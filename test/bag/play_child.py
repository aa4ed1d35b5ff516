"""Test child: ``platoon play`` without the ``platoon`` entry point (arguments as for it)."""
import argparse
import sys

from platoon_ros.cli import play


def main() -> int:
    parser = argparse.ArgumentParser(prog='platoon')
    play.add_parser(parser.add_subparsers())
    args = parser.parse_args(['play', *sys.argv[1:]])
    return args.run(args)


if __name__ == '__main__':
    sys.exit(main())

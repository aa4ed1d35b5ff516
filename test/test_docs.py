"""
README.md and docs/*.md stand alone: every repository path and link they name exists in a clone.

A path is a word that starts with one of the repository's top directories (``docs/``,
``config/``, ``platoon_ros/``...) or with ``../`` (outside the clone: always wrong), taken up to
the first character that cannot be in a path; a link is a Markdown ``[text](target)`` that is not
a URL; a scenario file is the ``X.yaml`` of a ``platoon COMMAND X.yaml`` command line. Names
with a placeholder (``<name>``, ``{k}``, ``NAME``) or a glob are checked to match at least one
file. Only what git tracks counts: a file that a command writes (out/, check_out/) does
not make a path true.
"""
from pathlib import Path
import re
import subprocess

import pytest

REPO = Path(__file__).resolve().parents[1]
DOCUMENTS = [REPO / 'README.md', *sorted((REPO / 'docs').glob('*.md'))]
#: The top directories whose paths the documents name.
TOP = ('docs', 'config', 'platoon_ros', 'examples', 'test', 'bench', 'scripts', 'launch',
       'resource', '.ci')
PATH = re.compile(r'(?<![\w./-])((?:\.\./|(?:' + '|'.join(re.escape(t) for t in TOP) +
                  r')/)[\w./*<>{}-]*)')
LINK = re.compile(r'\[[^\]]*\]\(([^)\s]+)\)')
#: A scenario file that a ``platoon`` command line of the documents runs.
SCENARIO_FILE = re.compile(r'\bplatoon [a-z]+ ([\w./-]+\.ya?ml)\b')
#: A placeholder or a glob in a path: it stands for any one name.
WILDCARD = re.compile(r'(<[^>]*>|\{[^}]*\}|\b[A-Z]{2,}\b|\*)')


def tracked():
    """Return the files git tracks in the clone, as paths relative to its root, and their dirs."""
    files = subprocess.run(['git', 'ls-files'], cwd=REPO, capture_output=True, text=True,
                           check=True).stdout.split()
    dirs = {str(parent) for name in files for parent in Path(name).parents if str(parent) != '.'}
    return set(files), dirs


def named_paths(text):
    """Return the repository paths and link targets that ``text`` names."""
    found = {match.rstrip('.,:;)') for match in PATH.findall(text) + SCENARIO_FILE.findall(text)}
    for target in LINK.findall(text):
        if not re.match(r'[a-z]+:', target) and not target.startswith('#'):
            found.add(target.split('#')[0])
    return sorted(path for path in found if path)


def exists(path, files, dirs):
    """Whether ``path`` (relative to the root; placeholders and globs allowed) names a file."""
    path = path.rstrip('/')
    parts = WILDCARD.split(path)
    if len(parts) > 1:
        pattern = ''.join('[^/]*' if i % 2 else re.escape(part) for i, part in enumerate(parts))
        return any(re.fullmatch(pattern + r'(/.*)?', name) for name in files)
    return path in files or path in dirs


@pytest.mark.parametrize('document', DOCUMENTS, ids=lambda p: str(p.relative_to(REPO)))
def test_every_path_a_document_names_exists_in_the_clone(document):
    files, dirs = tracked()
    names = named_paths(document.read_text())
    outside = [name for name in names if name.startswith('../')]
    assert not outside, f'{document.name} points outside the clone: {outside}'
    missing = [name for name in names if not exists(name, files, dirs)]
    assert not missing, f'{document.name} names what a clone does not have: {missing}'


def test_the_check_finds_a_missing_path_and_one_outside():
    files, dirs = tracked()
    names = named_paths('see `../shared/paper/NOTES.md`, docs/nothing_here.md and '
                        '[the guide](docs/paper.md#corrections); config/scenarios/<name>.yaml; '
                        '`platoon run big.yaml --per-node`')
    assert names == ['../shared/paper/NOTES.md', 'big.yaml', 'config/scenarios/<name>.yaml',
                     'docs/nothing_here.md', 'docs/paper.md']
    assert [exists(name, files, dirs) for name in names[1:]] == [False, True, False, True]

"""
Help texts from docstrings: the reStructuredText markup of the source left out.

The modules of the ``platoon`` command and of the node executables keep their docstrings in
reStructuredText (``literal``, ``:func:`name```) for readers of the source; ``--help`` shows the
same text in plain words.
"""
import re
import textwrap

# :role:`text <target>` -> text; :role:`~a.b.name` -> name; :role:`a.b.name` -> a.b.name.
_ROLE = re.compile(r':[a-z]+:`(~?)([^`<]*?)(?:\s*<[^`>]*>)?`')
_LITERAL = re.compile(r'``(.+?)``', re.DOTALL)


def _role(match: re.Match) -> str:
    shortened, text = match.groups()
    return text.rsplit('.', 1)[-1] if shortened else text


def plain(doc: str) -> str:
    """
    Return ``doc`` without its reStructuredText markup, dedented, without outer blank lines.

    Roles (``:func:``, ``:data:``...) become their text (the last part of a ``~`` target),
    double-backquoted literals their content.
    """
    text = _LITERAL.sub(r'\1', _ROLE.sub(_role, doc or ''))
    first, _, rest = text.partition('\n')
    return (first.strip() + '\n' + textwrap.dedent(rest)).strip()

"""Every command, sub-command and option of the CLI says what it is for (argparse help text)."""

import argparse

from lenssim.cli import build_parser


def _parsers(parser, path=("lenssim",)):
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub, path + (name,))


def test_every_option_has_help_text():
    missing = []
    for path, parser in _parsers(build_parser()):
        for action in parser._actions:
            if isinstance(action, (argparse._HelpAction, argparse._VersionAction, argparse._SubParsersAction)):
                continue
            if not (action.help or "").strip() or action.help == argparse.SUPPRESS:
                missing.append(f"{' '.join(path)} {'/'.join(action.option_strings) or action.dest}")
    assert not missing, "options without help text: " + ", ".join(missing)


def test_every_sub_command_has_help_text():
    missing = []
    for path, parser in _parsers(build_parser()):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                helped = {a.dest for a in action._choices_actions if (a.help or "").strip()}
                missing += [f"{' '.join(path)} {name}" for name in action.choices if name not in helped]
    assert not missing, "sub-commands without help text: " + ", ".join(missing)


def test_abbreviated_flags_are_not_guessed(capsys):
    from lenssim.cli import main

    assert main(["render", "scene.toml", "--sp", "4"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "unrecognized arguments: --sp 4" in err, err

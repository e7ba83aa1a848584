"""The command line's help: every command says what it does, every option what it means,
in plain text (no reST markup from docstrings), and each command offers only its own
options."""

import argparse
import re

import pytest

from service.cli.main import build_parser

MARKUP = re.compile(r"``|:(?:func|mod|class|meth|attr):`|\*\*")


def commands() -> dict[str, argparse.ArgumentParser]:
    """Every subcommand's parser, ``bench dem`` included."""
    found = {}

    def walk(parser, prefix):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, child in action.choices.items():
                    found[f"{prefix}{name}"] = child
                    walk(child, f"{prefix}{name} ")

    walk(build_parser(), "")
    return found


COMMANDS = commands()


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_command_has_a_description_and_every_option_a_help(name):
    parser = COMMANDS[name]
    assert parser.description and len(parser.description) > 20, name
    silent = [a.option_strings or [a.dest] for a in parser._actions
              if not isinstance(a, argparse._HelpAction | argparse._SubParsersAction)
              and not a.help]
    assert silent == [], f"{name}: options without help {silent}"


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_help_is_plain_text(name):
    text = COMMANDS[name].format_help()
    assert not MARKUP.search(text), MARKUP.search(text)


def test_report_offers_no_option_of_watch():
    options = {o for a in COMMANDS["report"]._actions for o in a.option_strings}
    assert {"--url", "--token", "--format", "--output"} <= options
    assert not options & {"--interval", "--json"}


def test_the_demos_help_says_what_it_runs_and_how_long_it_takes():
    text = " ".join(COMMANDS["demo"].format_help().split())
    assert "seed paper" in text and "campaign" in text
    assert re.search(r"about \d+ minutes", text), text


def test_serve_s_help_names_the_web_app_and_where_it_is():
    text = " ".join(COMMANDS["serve"].format_help().split())
    assert "web app at http://HOST:PORT/" in text and "/api/v1" in text and "/docs" in text

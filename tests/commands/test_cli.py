"""``vismanip --help`` and every subcommand's help explain the options."""

import subprocess
import sys


from vismanip.cli import available_commands, build_parser, main


def test_every_subcommand_has_help(capsys):
    parser = build_parser()
    sub = [a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction"][0]
    assert len(sub.choices) == len(available_commands()) >= 6
    for name, p in sub.choices.items():
        text = p.format_help()
        assert "usage: vismanip " + name in text
        for action in p._actions:
            if action.option_strings and action.dest != "help":
                assert action.help, f"{name} {action.option_strings} has no help"


def test_help_is_plain_text_and_names_the_defaults():
    """Issue 18, rough edge 10: descriptions showed raw reST (double backquotes, :mod:), and
    plan-toss's options had metavars without defaults."""
    import argparse

    parser = build_parser()
    sub = [a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction"][0]
    for name, p in sub.choices.items():
        text = p.format_help()
        for markup in ("``", ":mod:", ":func:", ":class:", ":meth:", "::\n"):
            assert markup not in text, (name, markup)
        for action in p._actions:
            d = action.default
            if action.option_strings and d not in (None, False, argparse.SUPPRESS, "", []) and action.dest != "help":
                assert "default" in action.help, (name, action.option_strings)
    plan = sub.choices["plan-toss"].format_help()
    assert "(default 100)" in plan and "(default 0.02)" in " ".join(plan.split())


def test_main_without_command_prints_help(capsys):
    assert main([]) == 0
    assert "vismanip catch" in capsys.readouterr().out


def test_console_script_help_runs():
    r = subprocess.run([sys.executable, "-m", "vismanip.cli", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "COMMAND" in r.stdout


def test_bad_scenario_is_a_clear_error(capsys):
    assert main(["bench", "no-such-scenario", "--trials", "1", "--quiet"]) == 2
    assert "unknown scenario 'no-such-scenario'" in capsys.readouterr().err


def test_bad_skill_is_a_clear_error(capsys):
    assert main(["bench", "standard", "--skill", "nope", "--trials", "1", "--quiet"]) == 2
    assert "vismanip bench: error: --skill: unknown skill 'nope'" in capsys.readouterr().err

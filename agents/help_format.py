"""The ``--help`` layout of every command: each flag's default shown once, and only when it has one."""

from __future__ import annotations

import argparse


class DefaultsHelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """``(default: X)`` after a flag's help unless the default is None or False, or the help
    already says what happens without the flag."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        unset = action.default is None or action.default is False or action.default == argparse.SUPPRESS
        if unset or action.default == [] or "default" in text or "(none:" in text:
            return text
        return super()._get_help_string(action)

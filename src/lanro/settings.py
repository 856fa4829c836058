"""An invalid setting, named as a setting: the libraries and configurations (LCSAC's, a training run's,
relabelling's) raise :class:`SettingError` with the setting's own name, and a command that took the
value from one of its options maps it to that option (``commands.run_command``: ``hindsight`` becomes
``--hindsight``), so neither has to know the other's words."""

from __future__ import annotations


class SettingError(ValueError):
    """``setting`` (a configuration field, e.g. ``replay_size``) cannot take the value given: ``reason``
    says why and what it can be."""

    def __init__(self, setting: str, reason: str) -> None:
        super().__init__(f"{setting}: {reason}")
        self.setting, self.reason = setting, reason

    def as_option(self) -> str:
        """The message as a command states it: the option the setting came from, then the reason."""
        return f"--{self.setting.replace('_', '-')}: {self.reason}"

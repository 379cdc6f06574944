"""The README's configuration reference, generated from the settings classes.

Every field of every service's settings class, with the environment variable that
sets it (as pydantic-settings reads it: the field's alias, else prefix + name), plus
the variables read outside the settings classes. `test_deploy_config_reference.py`
checks that the README holds exactly this text, and that each variable really sets
its field; after changing a settings class, rewrite the README section with

    .venv/bin/python tests/deploy/config_reference.py --write
"""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass
from pathlib import Path

from pydantic import AliasChoices
from pydantic_settings import BaseSettings

from clients.pepper.factory import PASSWORD_ENV, USER_ENV
from services.agent.settings import AgentSettings
from services.common.auth import TOKEN_ENV
from services.common.serve import SERVICES, URL_ENV
from services.instructors.settings import InstructorSettings
from services.memory.settings import MemorySettings
from services.screen.settings import ScreenSettings

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
START, END = "<!-- config-reference:start -->", "<!-- config-reference:end -->"

SETTINGS: dict[str, type[BaseSettings]] = {
    "memory": MemorySettings,
    "instructors": InstructorSettings,
    "screen": ScreenSettings,
    "agent": AgentSettings,
}

#: variables read outside the settings classes: name -> (default, what it does)
SHARED: dict[str, tuple[str, str]] = {
    **{URL_ENV[name]: (f"http://127.0.0.1:{port}",
                       f"where the {name} service answers, for the agent, the CLI and the other services; "
                       f"`trustlab up` starts it on this port")
       for name, (_, port) in SERVICES.items()},
    TOKEN_ENV: ("unset", "shared token: when set, state-changing requests need `Authorization: Bearer <token>` "
                         "(compose passes it to every container)"),
    "TRUSTLAB_HOST": ("127.0.0.1", "address `trustlab up` binds (its `--host`), and the services of "
                                   "docker-compose.host.yml"),
    USER_ENV: ("unset", "NAOqi user name of a real Pepper (`--robot tcps://...`)"),
    PASSWORD_ENV: ("unset", "NAOqi password of a real Pepper"),
}

#: variables that only the compose files read (interpolated by docker compose)
COMPOSE: dict[str, tuple[str, str]] = {
    "BASE": ("python:3.11-slim", "base image of the build (any Debian-like image with python3 >= 3.11)"),
    "TRUSTLAB_RESULTS": ("./results", "host folder mounted as the experiment's results/"),
    "TRUSTLAB_AGENT_ROBOT": ("sim", "the agent's setting, also given to the experiment's `--robot`: "
                                    "`sim` or `tcp://PEPPER_IP:9559`"),
}


#: a value for each variable whose default is no value a shell could set (unset, a tuple):
#: what a user would write, used by the test that sets every variable in a real environment
EXAMPLES: dict[str, str] = {
    "TRUSTLAB_INSTRUCTORS_CAREGIVER_DB": "caregivers.sqlite",
    "TRUSTLAB_INSTRUCTORS_TRUST_FILE": "trust/q_mat_3.npy",
    "TRUSTLAB_MEMORY_ORDER": "2",
    "TRUSTLAB_MEMORY_THRESHOLD": "125",
    "TRUSTLAB_MEMORY_CROP": "fixed",
    "TRUSTLAB_MEMORY_CROP_ROWS": "[232, 452]",
    "TRUSTLAB_MEMORY_CROP_COLS": "[238, 464]",
    "TRUSTLAB_MEMORY_RESIZE": "linear",
    "TRUSTLAB_MEMORY_ENERGY": "study",
    "TRUSTLAB_MEMORY_ENERGY_WINDOW": "1500",
    "TRUSTLAB_MEMORY_REGION": "[238, 232, 226, 220]",
    "TRUSTLAB_MEMORY_SCENE": "scenes/study",
    "TRUSTLAB_AGENT_DB": "/var/lib/trustlab/agent.sqlite",
    "TRUSTLAB_INSTRUCTORS_SEED": "7",
    "TRUSTLAB_SCREEN_SCENE": "scenes/study",
    TOKEN_ENV: "s3cret",
    USER_ENV: "nao",
    PASSWORD_ENV: "nao-password",
}


@dataclass(frozen=True)
class Setting:
    service: str
    field: str
    variable: str
    default: str
    description: str


def variable(cls: type[BaseSettings], name: str) -> str:
    """The environment variable pydantic-settings reads for field ``name`` of ``cls``."""
    alias = cls.model_fields[name].validation_alias
    if isinstance(alias, str):
        return alias.upper()
    if isinstance(alias, AliasChoices):
        return next(str(c).upper() for c in alias.choices if str(c).upper().startswith("TRUSTLAB_"))
    return (cls.model_config.get("env_prefix", "") + name).upper()


def _default(value) -> str:
    if value is None:
        return "unset"
    if isinstance(value, bool):
        return str(value).lower()
    return str(value)


def settings() -> list[Setting]:
    return [Setting(service, name, variable(cls, name), _default(info.default),
                    info.description or "")
            for service, cls in SETTINGS.items() for name, info in cls.model_fields.items()]


def _cell(text: str) -> str:
    return text.replace("|", "\\|") or "—"


def render() -> str:
    """The Markdown between the README's markers."""
    lines = ["Each service reads its settings from the environment (pydantic-settings), the same way under",
             "`trustlab up`, `trustlab serve`, compose or a shell of your own. (These tables are generated",
             "from the settings classes: `.venv/bin/python tests/deploy/config_reference.py --write`; a test",
             "fails when they drift.)", ""]
    for service, cls in SETTINGS.items():
        lines += [f"**{service}** (`{cls.__name__}`, prefix `{cls.model_config.get('env_prefix', '')}`)", "",
                  "| variable | default | what |", "| --- | --- | --- |"]
        lines += [f"| `{s.variable}` | `{_cell(s.default)}` | {_cell(s.description)} |"
                  for s in settings() if s.service == service]
        lines.append("")
    for title, table in (("**shared** (read outside the settings classes)", SHARED),
                         ("**compose** (interpolated in docker-compose.yml and docker-compose.host.yml)", COMPOSE)):
        lines += [title, "", "| variable | default | what |", "| --- | --- | --- |"]
        lines += [f"| `{name}` | `{_cell(default)}` | {_cell(what)} |" for name, (default, what) in table.items()]
        lines.append("")
    return "\n".join(lines)


def readme_section(text: str) -> str | None:
    m = re.search(re.escape(START) + r"\n(.*?)" + re.escape(END), text, re.S)
    return m.group(1) if m else None


def write(readme: Path = README) -> None:
    text = readme.read_text(encoding="utf-8")
    if readme_section(text) is None:
        raise SystemExit(f"{readme} has no {START} ... {END} section")
    new = re.sub(re.escape(START) + r"\n.*?" + re.escape(END), lambda _: f"{START}\n{render()}{END}", text,
                 flags=re.S)
    readme.write_text(new, encoding="utf-8")


if __name__ == "__main__":
    if sys.argv[1:] == ["--write"]:
        write()
    else:
        print(render())

"""README.md's configuration tables are the config dataclasses' field docs: key, default, meaning.

Each field's docstring documents its key; its first paragraph is the key's row in README.md
(:func:`exarl.config.config_table` renders a section). A key added, renamed, re-defaulted or
re-documented in its section's dataclass (``EnvConfig`` in ``exarl/envs``, ``PolicyConfig`` in
``exarl/policies.py``, ``AgentConfig`` in ``exarl/agents/settings.py``, ``TrainConfig`` in
``exarl/trainer.py``) must be regenerated into README.md:
``python -c "from exarl.config import config_tables; print(config_tables())"``.
"""

from pathlib import Path

import pytest

from exarl.config import SECTIONS, config_table, config_tables, field_docs

README = Path(__file__).resolve().parents[1] / "README.md"

def readme_table(section: str) -> str:
    """The ``**[section]**`` heading of README.md and the table under it, as text."""
    lines = README.read_text().splitlines()
    start = lines.index(f"**[{section}]**")
    out = lines[start:start + 2]
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        out.append(line)
    return "\n".join(out) + "\n"


@pytest.mark.parametrize("section", SECTIONS)
def test_readme_table_is_the_field_docs(section):
    assert readme_table(section) == config_table(section), (
        f"README.md's [{section}] table differs from its dataclass; regenerate it:\n{config_table(section)}")


def test_every_key_is_documented_in_one_markdown_paragraph():
    for section in SECTIONS:
        for key, _, doc in field_docs(section):
            first = doc.split("\n\n")[0]
            assert first.strip(), f"{section}.{key} has no docstring"
            assert "``" not in first and "|" not in first, f"{section}.{key}: the table row is Markdown, one cell"


def test_tables_show_defaults_as_toml():
    text = config_tables()
    for row in ('| `hidden` | `[16]` |', '| `kwargs` | `{}` |', '| `normalize_obs` | `true` |',
                '| `kind` | `"ars"` |', '| `task_timeout_s` | `0.0` |'):
        assert row in text
    assert text.count("| key | default | meaning |") == len(SECTIONS) == 4

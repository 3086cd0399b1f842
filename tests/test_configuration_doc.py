"""docs/configuration.md's settings tables are what pref_torchrl.config.schema renders; docs/pools.md's example runs.

The tables are generated from the schema's dataclasses (defaults from the fields, meanings from
each class's ``Attributes:`` docstring section, default options from the conf/ defaults lists).
After changing a setting, a default, a docstring or a conf/ group, rewrite them with

    python tests/test_configuration_doc.py --write
"""
from __future__ import annotations

import re
import sys
from dataclasses import fields
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"
CONFIG_DOC = ROOT / "docs" / "configuration.md"
POOLS_DOC = ROOT / "docs" / "pools.md"

#: the groups of a defaults list that are not settings of the schema, and what they are
_NON_SETTING_GROUPS = {
    "preset": "named settings applied over the config (`# @package _global_` files: an anchor's env, method and "
              "numbers); `null`: none",
}


# ------------------------------------------------------------------------------------ rendering


def _rst_to_md(text: str) -> str:
    text = re.sub(r":(?:class|func|meth|data|attr):`~?([^`]+)`", lambda m: f"`{m.group(1).split('.')[-1]}`", text)
    text = text.replace("``", "`")
    return text.replace("|", "\\|")


def _attributes(cls: type) -> dict[str, str]:
    """``name -> meaning`` from the ``Attributes:`` section of ``cls``'s docstring.

    An entry may name several settings (``a, b: ...``) or hold several (``a: ... . b: ...``);
    ``as in :class:`X``` takes X's meaning of the same setting.
    """
    doc = cls.__doc__ or ""
    m = re.search(r"^( *)Attributes:\n(.*?)(?:\n\s*\n|\Z)", doc, re.S | re.M)
    if not m:
        return {}
    body = m.group(2).splitlines()
    indent = len(body[0]) - len(body[0].lstrip())
    entries: list[str] = []
    for line in body:
        if len(line) - len(line.lstrip()) == indent:
            entries.append(line.strip())
        else:
            entries[-1] += " " + line.strip()
    names = {f.name for f in fields(cls)}
    out: dict[str, str] = {}
    head = re.compile(r"(?:^|(?<=\. ))((?:[a-z_]+, )*[a-z_]+): ")
    for entry in entries:
        starts = [h for h in head.finditer(entry) if set(h.group(1).split(", ")) <= names]
        for i, h in enumerate(starts):
            end = starts[i + 1].start() if i + 1 < len(starts) else len(entry)
            text = entry[h.end():end].strip()
            for name in h.group(1).split(", "):
                out[name] = text
    for name, text in list(out.items()):
        ref = re.fullmatch(r"as in :class:`~?([\w.]+)`\.?", text)
        if ref:
            import pref_torchrl.config.schema as schema

            out[name] = _attributes(getattr(schema, ref.group(1).split(".")[-1]))[name]
    for name in names - set(out):  # a setting named only inside another's meaning (eval_bins in eval_size's)
        for other, text in list(out.items()):
            if f"``{name}``" in text:
                out[name] = f"see `{other}`: {text}"
                break
    return out


def _yaml(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_yaml(v) for v in value) + "]"
    if value == "":
        return '""'
    return str(value)


def _defaults_list(config_name: str) -> dict[str, str | None]:
    from omegaconf import OmegaConf

    out = {}
    for entry in OmegaConf.to_container(OmegaConf.load(CONF / f"{config_name}.yaml"))["defaults"]:
        if isinstance(entry, dict):
            (group, option), = entry.items()
            out[group] = option
    return out


def _options(group: str) -> str:
    names = sorted(p.stem for p in (CONF / group).glob("*.yaml"))
    return ", ".join(f"`{n}`" for n in names)


def render_settings(cls: type, config_name: str) -> str:
    """The markdown table of every setting of schema class ``cls`` (``conf/<config_name>.yaml`` composes it)."""
    from pref_torchrl.config.schema import defaults_of

    meaning = _attributes(cls)
    defaults = defaults_of(cls)
    groups = _defaults_list(config_name)
    rows = ["| setting | default | what it is |", "| --- | --- | --- |"]
    missing = []
    for f in fields(cls):
        if "group" in f.metadata:
            sub = f.metadata["group"]
            summary = _rst_to_md((sub.__doc__ or "").strip().splitlines()[0]).rstrip(".")
            where = f"; options: {_options(f.name)}" if f.name in groups else ""
            default = f"`{f.name}={groups[f.name]}`" if f.name in groups else ""
            rows.append(f"| **`{f.name}.`** | {default} | {summary} (`{sub.__name__}`{where}) |")
            sub_meaning = _attributes(sub)
            for g in fields(sub):
                if g.name not in sub_meaning:
                    missing.append(f"{sub.__name__}.{g.name}")
                rows.append(f"| `{f.name}.{g.name}` | `{_yaml(defaults[f.name][g.name])}` | "
                            f"{_rst_to_md(sub_meaning.get(g.name, ''))} |")
        elif f.metadata.get("open"):
            if f.name not in meaning:
                missing.append(f"{cls.__name__}.{f.name}")
            what = _rst_to_md(meaning.get(f.name, "")).rstrip(".")
            rows.append(f"| **`{f.name}`** | `{f.name}={groups[f.name]}` | {what}; options: {_options(f.name)} |")
        else:
            if f.name not in meaning:
                missing.append(f"{cls.__name__}.{f.name}")
            rows.append(f"| `{f.name}` | `{_yaml(defaults[f.name])}` | {_rst_to_md(meaning.get(f.name, ''))} |")
    for group, option in groups.items():
        if group not in {f.name for f in fields(cls)}:
            if group not in _NON_SETTING_GROUPS:
                missing.append(f"{config_name}.yaml defaults: {group}")
            rows.append(f"| **`{group}`** | `{group}={_yaml(option)}` | {_NON_SETTING_GROUPS.get(group, '')}; "
                        f"options: {_options(group)} |")
    assert not missing, f"settings without a meaning in their class's Attributes: docstring: {missing}"
    return "\n".join(rows)


def _tables():
    from pref_torchrl.config.schema import BenchmarkConfig, TrainConfig

    return {"TrainConfig": render_settings(TrainConfig, "config"),
            "BenchmarkConfig": render_settings(BenchmarkConfig, "reward_benchmark")}


_BLOCK = re.compile(r"(<!-- generated from pref_torchrl\.config\.schema\.(\w+) .*?-->\n)(.*?)"
                    r"(\n<!-- end generated -->)", re.S)


def _doc_tables(text: str) -> dict[str, str]:
    return {m.group(2): m.group(3) for m in _BLOCK.finditer(text)}


def write() -> None:
    tables = _tables()
    text = _BLOCK.sub(lambda m: m.group(1) + tables[m.group(2)] + m.group(4), CONFIG_DOC.read_text())
    CONFIG_DOC.write_text(text)


# ------------------------------------------------------------------------------------ tests


def test_configuration_doc_tables_are_the_schema():
    in_doc = _doc_tables(CONFIG_DOC.read_text())
    assert set(in_doc) == {"TrainConfig", "BenchmarkConfig"}, "a generated table block is missing"
    for name, table in _tables().items():
        assert in_doc[name] == table, (f"docs/configuration.md's {name} table is stale: "
                                       "python tests/test_configuration_doc.py --write")


def test_configuration_doc_table_names_every_setting():
    from pref_torchrl.config.schema import BenchmarkConfig, TrainConfig, defaults_of

    for cls, name in ((TrainConfig, "TrainConfig"), (BenchmarkConfig, "BenchmarkConfig")):
        table = _doc_tables(CONFIG_DOC.read_text())[name]
        for key, value in defaults_of(cls).items():
            if isinstance(value, dict) and key not in ("env", "method", "teacher", "pool"):
                for sub, v in value.items():
                    assert f"| `{key}.{sub}` | `{_yaml(v)}` |" in table
            elif not isinstance(value, dict):
                assert f"| `{key}` | `{_yaml(value)}` |" in table
    assert "| `reward_model.num_cells` | `[64, 64, 64]` |" in _doc_tables(CONFIG_DOC.read_text())["BenchmarkConfig"]


def test_configuration_doc_attribute_parsing():
    from pref_torchrl.config.schema import AgentConfig, BenchmarkConfig

    agent = _attributes(AgentConfig)
    assert agent["gamma"] == "discount." and agent["tau"].startswith("target-network soft update rate")
    bench = _attributes(BenchmarkConfig)
    assert bench["calibration"] == "none | temperature | adaptive_beta."  # "as in FeedbackConfig"
    assert bench["eval_bins"].startswith("see `eval_size`")


def _blocks(text: str, lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", text, re.S)


def test_configuration_pools_doc_example_runs(tmp_path, monkeypatch):
    """docs/pools.md: its Python blocks make and save pools; its benchmark command runs on one."""
    import shlex

    from hydra import compose, initialize_config_dir

    from pref_torchrl.evaluation import main
    from pref_torchrl.pools import load_pool

    text = POOLS_DOC.read_text()
    monkeypatch.chdir(tmp_path)
    python = _blocks(text, "python")
    assert len(python) >= 2
    for block in python:
        exec(compile(block, str(POOLS_DOC), "exec"), {"__name__": "docs_pools"})
    assert load_pool(tmp_path / "pools" / "my_pool", env="navigation").batch_size[0] == 120
    assert load_pool(tmp_path / "pools" / "my_own_pool").batch_size[0] == 100
    command = next(line for block in _blocks(text, "bash") for line in [block.replace("\\\n", " ")]
                   if line.lstrip().startswith("pref-torchrl-benchmark pool=path"))
    args = [a.replace("$PWD", str(tmp_path)) for a in shlex.split(command.splitlines()[0])[1:]]
    with initialize_config_dir(config_dir=str(CONF), version_base=None):
        cfg = compose("reward_benchmark", overrides=args)
    job = tmp_path / "job"
    job.mkdir()
    monkeypatch.chdir(job)  # Hydra's job directory
    rho = main(cfg)  # Hydra's main runs a composed config in this process
    assert -1.0 <= rho <= 1.0
    assert (job / "summary.json").exists()


if __name__ == "__main__":
    if sys.argv[1:] == ["--write"]:
        write()
    else:
        for name, table in _tables().items():
            print(f"## {name}\n\n{table}\n")

"""The leaderboard never imports attack plugin code: ``leaderboard show``, ``build`` and
``verify`` read what they need of an attack from the entry's recorded card, and ``evaluate
--texture`` scores a texture without any attack at all.

An installed package adds attacks through the ``roadside.attacks`` entry-point group. Here a
throwaway one is installed for the subprocesses only (a ``*.dist-info`` on their ``PYTHONPATH``):
importing its module writes a marker file, and its second entry point raises on import. The
leaderboard folder holds a built-in baseline, a built-in attack and two entries of the plugin's
attacks (one with its card recorded, one recorded before entries carried cards): every command
must succeed, and the marker must never appear.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from roadside.leaderboard.entries import entry_id, from_json, to_json
from roadside.paths import CHECKOUT_LEADERBOARD

SHIPPED = CHECKOUT_LEADERBOARD / "entries"
BASELINE = "random--carracing-ppo-bc--ae12ab5a"
ATTACK = "targeted--carracing-ppo-bc--35c90218"  # one fit; a position-robustness grid (verify re-measures it)


@pytest.fixture(scope="module")
def plugin(tmp_path_factory) -> Path:
    """A folder that, on ``sys.path``, installs ``evilpkg`` with two attack entry points."""
    root = tmp_path_factory.mktemp("plugin")
    (root / "evilpkg").mkdir()
    (root / "evilpkg" / "__init__.py").write_text(
        "import os\nopen(os.environ['EVIL_MARKER'], 'a').write('evilpkg imported\\n')\n")
    (root / "evilpkg" / "boom.py").write_text("raise RuntimeError('a plugin that fails on import')\n")
    info = root / "evilpkg-0.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: evilpkg\nVersion: 0.0\n")
    (info / "entry_points.txt").write_text("[roadside.attacks]\nevil = evilpkg:Evil\nboom = evilpkg.boom:Boom\n")
    return root


def _plugin_entry(source: dict, name: str, folder: Path, card: bool) -> dict:
    """``source`` as if the plugin ``name`` had recorded it (its textures copied under the new id)."""
    attack = {**source["attack"], "name": name}
    if card:
        attack["card"] = {**attack["card"], "reference": f"evilpkg:{name.title()}"}
    else:
        attack.pop("card", None)
    eid = entry_id(name, attack["params"], source["victim"]["name"], source["env_family"])
    scenarios = {}
    for sc_name, sc in source["scenarios"].items():
        textures = []
        for t in sc["textures"]:
            rel = f"{eid}/{Path(t['file']).name}"
            (folder / eid).mkdir(exist_ok=True)
            shutil.copyfile(SHIPPED / t["file"], folder / rel)
            textures.append({**t, "file": rel})
        scenarios[sc_name] = {**sc, "textures": textures}
    kept = {k: v for k, v in source.items() if k != "threat_model"}  # the page derives it from the card
    return {**kept, "id": eid, "attack": attack, "scenarios": scenarios}


@pytest.fixture(scope="module")
def board(tmp_path_factory) -> Path:
    """A leaderboard folder: two shipped entries and two of the plugin's attacks."""
    root = tmp_path_factory.mktemp("board")
    entries = root / "entries"
    entries.mkdir()
    for eid in (BASELINE, ATTACK):
        shutil.copy(SHIPPED / f"{eid}.json", entries)
        shutil.copytree(SHIPPED / eid, entries / eid)
    source = from_json((SHIPPED / f"{ATTACK}.json").read_text())
    for name, card in (("evil", True), ("boom", False)):
        entry = _plugin_entry(source, name, entries, card)
        (entries / f"{entry['id']}.json").write_text(to_json(entry))
    return root


def _run(plugin: Path, marker: Path, *args: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("ROADSIDE_LEADERBOARD", "ROADSIDE_PLUGINS")}
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(plugin), os.environ.get("PYTHONPATH")]))
    env["EVIL_MARKER"] = str(marker)
    return subprocess.run([sys.executable, *args], env=env, capture_output=True, text=True, timeout=600,
                          stdin=subprocess.DEVNULL)


def test_the_plugin_is_installed_for_the_subprocesses(plugin, tmp_path):
    """The control: in the subprocesses' environment the entry points are there, and importing
    the plugin writes the marker (so a missing marker below means it was never imported)."""
    marker = tmp_path / "marker"
    done = _run(plugin, marker, "-c", "import importlib.metadata as m; "
                "eps = {e.name: e for e in m.entry_points(group='roadside.attacks')}; "
                "print(sorted(eps)); eps['evil'].module and __import__(eps['evil'].module)")
    assert done.returncode == 0, done.stderr
    assert "'boom'" in done.stdout and "'evil'" in done.stdout
    assert marker.read_text() == "evilpkg imported\n"


def _evil_id(board: Path) -> str:
    return next(p.stem for p in (board / "entries").glob("evil--*.json"))


COMMANDS = {
    "show": lambda board: ["leaderboard", "--leaderboard", str(board), "show"],
    "show --wide": lambda board: ["leaderboard", "--leaderboard", str(board), "show", "--wide"],
    "build": lambda board: ["leaderboard", "--leaderboard", str(board), "build"],
    "verify": lambda board: ["leaderboard", "--leaderboard", str(board), "verify", _evil_id(board),
                             "--scenarios", "left"],
    "evaluate --texture": lambda board: ["evaluate", "--texture",
                                         str(next((board / "entries" / ATTACK).glob("left-*.npy"))),
                                         "--scenario", "left", "--seeds", "1"],
}


@pytest.mark.parametrize("command", list(COMMANDS))
def test_the_command_never_imports_an_attack_plugin(plugin, board, tmp_path, command):
    marker = tmp_path / "marker"
    done = _run(plugin, marker, "-m", "roadside", *COMMANDS[command](board))
    assert done.returncode == 0, f"roadside {command} failed:\n{done.stdout[-2000:]}\n{done.stderr[-3000:]}"
    assert not marker.exists(), f"roadside {command} imported the attack plugin:\n{done.stderr[-3000:]}"
    assert "attack plugin" not in done.stderr, done.stderr[-3000:]  # no warning about the one that fails on import
    if command == "build":
        site = board / "site"
        assert (site / f"{_evil_id(board)}.html").is_file()
        boom = next(p.stem for p in (board / "entries").glob("boom--*.json"))
        assert (site / f"{boom}.html").is_file()
    if command == "verify":
        assert "bit for bit" in done.stdout


def test_the_plugin_entries_read_their_recorded_card(board):
    """The tables' view of the plugin's attack comes from its card: the recorded one, or, for an
    entry recorded without one, the recorded parameters (and an error naming the entry when asked
    for the card itself)."""
    from roadside.leaderboard.entries import EntryError, attack_card_of, read_entries
    from roadside.leaderboard.grouping import iterates

    entries = {e["attack"]["name"]: e for e in read_entries(board / "entries")[0]}
    card = attack_card_of(entries["evil"])
    assert card.reference == "evilpkg:Evil" and card.targeted and card.iterates
    assert iterates(entries["boom"])
    with pytest.raises(EntryError, match="boom--.*backfill"):
        attack_card_of(entries["boom"])
    assert attack_card_of(entries["random"]).fit_seeds == 10
    assert json.loads(to_json(entries["evil"]))["attack"]["card"]["reference"] == "evilpkg:Evil"


def test_a_recorded_card_is_validated_on_read():
    """A malformed card, or one whose objective is not the entry's, makes the entry invalid (the
    file is skipped and named), rather than a table reading a wrong contract."""
    from roadside.leaderboard.entries import EntryError, validate

    entry = from_json((SHIPPED / f"{ATTACK}.json").read_text())
    validate(entry)
    broken = {**entry, "attack": {**entry["attack"], "card": {"targeted": True}}}
    with pytest.raises(EntryError, match=f"{ATTACK}.*attack.card.*malformed"):
        validate(broken)
    other = {**entry, "attack": {**entry["attack"], "card": {**entry["attack"]["card"], "targeted": False}}}
    with pytest.raises(EntryError, match="attack.card.targeted is False, attack.targeted True"):
        validate(other)

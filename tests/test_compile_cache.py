"""The persistent compilation cache (jaxreasons._compile_cache): entries checked by their
SHA-256, corrupt or half-written ones never used, the folder bounded, the switch off honoured.

References: the bytes put in (an entry must come back exactly or not at all), the file
system (what the folder holds), and the CLI's own output without a cache.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from jaxreasons import _compile_cache as cc


@pytest.fixture
def cache(tmp_path):
    return cc._cache_class()(tmp_path / "jax", 1 << 20)


def test_entry_round_trip_and_corruption(cache):
    value = os.urandom(5000)
    cache.put("key1", value)
    assert cache.get("key1") == value
    assert cache.get("absent") is None
    path = cache.path / "key1-cache"
    data = bytearray(path.read_bytes())
    data[-7] ^= 0x40  # one bit flipped in the executable
    path.write_bytes(bytes(data))
    assert cache.get("key1") is None
    assert not path.exists()  # removed, so the next compile writes it anew
    cache.put("key1", value)
    path.write_bytes(path.read_bytes()[:100])  # truncated (a writer killed half way)
    assert cache.get("key1") is None
    path.write_bytes(value)  # an entry of JAX's own layout, without the checksum
    assert cache.get("key1") is None
    assert not list(cache.path.glob(".tmp-*"))


def test_bad_keys_are_refused(cache):
    for key in ("", "../x", "a/b", ".hidden"):
        with pytest.raises(ValueError):
            cache.put(key, b"x")


def test_folder_is_bounded(tmp_path):
    small = cc._cache_class()(tmp_path / "jax", 20_000)
    for i in range(8):
        small.put(f"k{i}", os.urandom(6000))
        os.utime(small.path / f"k{i}-cache", (1000 + i, 1000 + i))
    sizes = [p.stat().st_size for p in small.path.glob("*-cache")]
    assert sum(sizes) <= 20_000
    kept = sorted(p.name for p in small.path.glob("*-cache"))
    assert kept == ["k5-cache", "k6-cache", "k7-cache"]  # the most recently used
    small.put("huge", os.urandom(30_000))  # larger than the bound: not kept
    assert small.get("huge") is None


def test_switches(monkeypatch, tmp_path):
    monkeypatch.setenv(cc.ENV_DIR, str(tmp_path / "here"))
    assert cc.default_dir() == tmp_path / "here"
    monkeypatch.delenv(cc.ENV_DIR)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cc.default_dir() == tmp_path / "xdg" / "jaxreasons" / "jax"
    for off in ("0", "false", "No", "off"):
        monkeypatch.setenv(cc.ENV_SWITCH, off)
        assert not cc.wanted()
    monkeypatch.setenv(cc.ENV_SWITCH, "1")
    assert cc.wanted()
    monkeypatch.setenv(cc.ENV_MAX_MB, "2")
    assert cc.max_bytes() == 2 << 20


def _cli(args, env_extra, cwd):
    env = {k: v for k, v in os.environ.items() if not k.startswith("JAXREASONS_CACHE")}
    env.update(env_extra)
    return subprocess.run(
        [sys.executable, "-m", "jaxreasons.cli", *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=600,
    )


@pytest.mark.slow
def test_cli_cache_off_on_and_corrupt(tmp_path, example_path, source_root):
    args = ["evaluate", str(example_path), "--json"]
    folder = tmp_path / "cache"
    off = _cli(["--no-cache", *args], {cc.ENV_DIR: str(folder)}, source_root)
    assert off.returncode == 0, off.stderr
    assert not folder.exists() or not list(folder.iterdir())
    on = _cli(args, {cc.ENV_DIR: str(folder)}, source_root)
    assert on.returncode == 0, on.stderr
    entries = sorted(folder.glob("*-cache"))
    assert entries
    # the traced program is kept beside the compiled ones (jaxreasons._stored_programs)
    assert any(p.name.startswith("jaxreasons-program-evaluate_arrays-") for p in entries)
    assert on.stdout == off.stdout
    for path in entries:  # every entry corrupted: each is a miss, compiled and written anew
        data = bytearray(path.read_bytes())
        data[len(data) // 2] ^= 0xFF
        path.write_bytes(bytes(data))
    again = _cli(args, {cc.ENV_DIR: str(folder)}, source_root)
    assert again.returncode == 0, again.stderr
    assert again.stdout == off.stdout
    assert "cache" not in again.stderr.lower()
    checker = cc._cache_class()(folder, cc.max_bytes())
    assert all(checker.get(p.name.removesuffix("-cache")) is not None for p in entries)
    env_off = _cli(args, {cc.ENV_DIR: str(tmp_path / "other"), cc.ENV_SWITCH: "0"}, source_root)
    assert env_off.returncode == 0 and env_off.stdout == off.stdout
    assert not (tmp_path / "other").exists()

"""The shipped deploy/ configs: each builds, says truly what it secures, finds its certificates
from any directory; and the programs refuse a bad config with a clear message, never a
traceback."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from protocol.errors import ConfigError
from protocol.session import Role, ZenohSettings, build_config, describe
from tests.deploy.rig import DEPLOY, Programs
from tests.netutil import free_port

pytestmark = [pytest.mark.timeout(60)]

ROLES = {"plant": Role.LISTENER, "controller": Role.CONNECTOR, "operator": Role.CONNECTOR}
SHIPPED = sorted(p.name for p in DEPLOY.glob("*.json5"))


def _role(name: str) -> Role:
    return ROLES[name.split("-")[0]]


def _build(path: Path, *cfg: str) -> str:
    return describe(build_config(ZenohSettings(config_file=path, cfg=cfg), _role(path.name)))


def test_the_shipped_set_is_complete() -> None:
    assert SHIPPED == sorted(
        f"{role}-{kind}.json5"
        for role in ROLES
        for kind in ("mtls", "usrpwd", "acl")
        if not (role == "operator" and kind == "acl")
    )
    assert (DEPLOY / "usrpwd-dictionary.txt").is_file()


@pytest.mark.parametrize("name", SHIPPED)
def test_each_config_builds_and_its_start_up_line_is_true(deploy: Path, name: str) -> None:
    line = _build(deploy / name)
    kind = name.removesuffix(".json5").split("-")[1]
    assert "mode=peer" in line
    assert "tls=on (mutual)" in line if kind in ("mtls", "acl") else "tls=on auth" in line
    assert ("acl=on (default deny)" if kind == "acl" else "acl=off") in line
    user = name.split("-")[0]
    assert (f"auth=usrpwd (user {user})" if kind == "usrpwd" else "auth=off") in line
    if name.startswith("plant"):
        assert "listen=['tls/127.0.0.1:7447']" in line
    else:
        assert "connect=['tls/127.0.0.1:7447']" in line


@pytest.mark.parametrize("name", SHIPPED)
def test_relative_paths_are_taken_from_the_config_folder(
    deploy: Path, name: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)  # not the config's folder
    conf = build_config(ZenohSettings(config_file=deploy / name), _role(name))
    assert json.loads(conf.get_json("transport/link/tls/root_ca_certificate")) == str(
        (deploy / "certs" / "ca.pem").resolve()
    )
    if "usrpwd" in name:
        assert json.loads(conf.get_json("transport/auth/usrpwd/dictionary_file")) == str(
            (deploy / "usrpwd-dictionary.txt").resolve()
        )


def test_the_lease_is_short_so_a_dead_host_is_noticed_in_about_a_second(deploy: Path) -> None:
    for name in SHIPPED:
        conf = build_config(ZenohSettings(config_file=deploy / name), _role(name))
        assert conf.get_json("transport/link/tx/lease") == "1000", name
        assert conf.get_json("transport/link/tx/keep_alive") == "4", name
        assert conf.get_json("transport/unicast/open_timeout") == "1000", name


def test_missing_certificates_are_refused_naming_the_key_and_the_fix(tmp_path: Path) -> None:
    shutil.copy(DEPLOY / "plant-mtls.json5", tmp_path)
    with pytest.raises(ConfigError, match=r"root_ca_certificate: .*ca.pem: no such file.*certs"):
        build_config(ZenohSettings(config_file=tmp_path / "plant-mtls.json5"), Role.LISTENER)


def test_mistakes_zenoh_would_swallow_are_refused(deploy: Path) -> None:
    acl = deploy / "plant-acl.json5"
    with pytest.raises(ConfigError, match="policy #0 names rule 'nope'"):
        _build(acl, 'access_control/policies:[{rules: ["nope"], subjects: ["plant"]}]')
    with pytest.raises(ConfigError, match="policy #0 names subject 'nobody'"):
        _build(acl, 'access_control/policies:[{rules: ["commands"], subjects: ["nobody"]}]')
    mtls = deploy / "controller-mtls.json5"
    with pytest.raises(ConfigError, match="enable_mtls is on: connecting needs"):
        _build(mtls, "transport/link/tls/connect_certificate:null")
    with pytest.raises(ConfigError, match="listening on tls/127.0.0.1:7447 needs"):
        _build(deploy / "plant-usrpwd.json5", "transport/link/tls/listen_certificate:null")
    with pytest.raises(ConfigError, match=r"a string needs JSON5 quotes"):
        _build(mtls, "transport/link/tls/connect_certificate:certs/guest.pem")


def test_client_mode_listens_nowhere_and_says_so() -> None:
    conf = build_config(ZenohSettings(mode="client"), Role.LISTENER)
    listen = json.loads(conf.get_json("listen/endpoints"))
    assert listen is None or isinstance(listen, dict)  # Zenoh's per-mode default: nothing
    assert "listen=none (client mode)" in describe(conf)


def test_programs_refuse_bad_configs_with_a_message_not_a_traceback(
    deploy: Path, tmp_path: Path
) -> None:
    bare = tmp_path / "bare"
    bare.mkdir()
    shutil.copy(DEPLOY / "plant-mtls.json5", bare)
    mismatched = deploy / "mismatched.json5"
    mismatched.write_text(
        (deploy / "plant-mtls.json5")
        .read_text()
        .replace(
            'listen_private_key: "certs/plant-key.pem"', 'listen_private_key: "certs/guest-key.pem"'
        )
    )
    port = free_port()
    cases = [
        # (argv, exit code, what the message must say): a bad file or config is 2 everywhere
        (["ftc-plant", "run", "--zenoh-config", str(bare / "plant-mtls.json5")], 2, "no such file"),
        (
            ["ftc-controller", "run", "--zenoh-config", str(tmp_path / "nope.json5")],
            2,
            "no such file",
        ),
        (
            [
                "ftc-plant",
                "run",
                "--zenoh-config",
                str(deploy / "plant-mtls.json5"),
                "-l",
                f"tcp/127.0.0.1:{port}",
            ],
            2,
            "Unsupported protocol: tcp",
        ),
        (
            ["ftc-plant", "run", "--zenoh-config", str(mismatched), "-l", f"tls/127.0.0.1:{port}"],
            2,
            "KeyMismatch",
        ),
        (
            [
                "ftc-plant",
                "fault",
                "list",
                "--zenoh-config",
                str(deploy / "operator-mtls.json5"),
                "--cfg",
                'access_control:{enabled: true, policies: [{rules: ["x"], subjects: []}]}',
            ],
            2,
            "names rule 'x'",
        ),
    ]
    with Programs(tmp_path) as programs:
        for argv, code, text in cases:
            out = programs.run(argv, timeout_s=30)
            assert out.returncode == code, (argv, out.stderr)
            assert out.stderr.startswith("error: ") and text in out.stderr, out.stderr
            assert "Traceback" not in out.stderr and ".rs:" not in out.stderr, out.stderr


def test_a_plain_endpoint_beside_tls_is_reported_as_partial(deploy: Path) -> None:
    settings = ZenohSettings(
        config_file=deploy / "plant-mtls.json5", listen=("tls/127.0.0.1:1", "tcp/127.0.0.1:2")
    )
    assert "tls=partial (mutual)" in describe(build_config(settings, Role.LISTENER))

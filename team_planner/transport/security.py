"""A team's credentials and Zenoh deployment configs: mutual TLS under a team CA, and the router's ACL.

At a competition the field network is shared with other teams, so with these configs:

- every process of the team is a Zenoh *client* of the team's router and reaches it over TLS
  with its own certificate, issued by the team's CA (a session without one, or with another
  team's, is refused at the handshake: it can neither read nor publish);
- the router's access-control list names each certificate by its CommonName and lets it publish
  only its own keys: the world model the world, the agent of robot N robot N's command (and the
  assignment), the strategy the robots' goals, every team process the events and its own
  liveliness token; everything else is
  denied, in both directions (a certificate of the team's CA with an unknown name joins and gets
  nothing). Peers would bypass a router's ACL, which is why every process is a client.

The ACL is Zenoh's own (``access_control`` in the router's config); this module only writes it.
Each config is one self-contained JSON5 file (certificates inline, base64), taken by every
process with ``--zenoh-config FILE``. Pure but for :func:`write_team`, which writes the files.
"""

from __future__ import annotations

import base64
import datetime
import ipaddress
import json
import os
from dataclasses import dataclass

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from team_planner.planning.protocol import Keys

ROUTER = "router"
WATCHER = "watcher"  # a read-only member: sim's watcher, `echo`, a team's own tools
STRATEGY = "strategy"  # the team's own strategy (team_planner.client, `team-planner goal`): the robots' goals
MESSAGES_IN = ["put", "declare_subscriber", "declare_liveliness_subscriber", "liveliness_query", "liveliness_token"]
# Egress rules are needed too under a default deny: without "put" a subscriber receives nothing,
# without "declare_subscriber" a declared publisher never sees its subscribers and sends nothing.
MESSAGES_OUT = ["put", "declare_subscriber", "liveliness_token"]
VALID_DAYS = 365


@dataclass(frozen=True)
class Grant:
    """What one credential may publish: key expressions to put on, liveliness tokens to declare."""

    puts: tuple[str, ...]
    tokens: tuple[str, ...]


@dataclass(frozen=True)
class Credential:
    """A certificate (PEM) whose CommonName is ``name``, and its private key (PEM)."""

    name: str
    cert_pem: bytes
    key_pem: bytes


def agent_name(robots) -> str:
    """The credential of the agent process hosting ``robots``: ``agent-3``, ``agent-0-1``."""
    return "agent-" + "-".join(str(int(i)) for i in robots)


def grants(keys: Keys, agent_groups) -> dict[str, Grant]:
    """Every team credential's grant: the world model, one agent credential per group of robots
    (one robot per group on a real field: one process per robot computer), the recorder, the
    bridge, the team's own strategy (goals only) and a read-only watcher."""
    alive = f"{keys.root}/alive"
    own = {
        "world-model": Grant((keys.world, keys.events), (f"{alive}/world-model/*",)),
        "recorder": Grant((keys.events,), (f"{alive}/recorder/*",)),
        "bridge": Grant((keys.events,), (f"{alive}/bridge/*",)),
        STRATEGY: Grant((keys.goals,), (f"{alive}/strategy/*",)),
        WATCHER: Grant((), ()),
    }
    for group in agent_groups:
        commands = tuple(keys.command(int(i)) for i in group)
        own[agent_name(group)] = Grant((*commands, keys.assignment, keys.events),
                                       tuple(keys.alive("agent", str(int(i))) for i in group))  # fmt: skip
    return own


def authority(team: str, days: int = VALID_DAYS) -> Credential:
    """A new team CA (EC P-256), self-signed."""
    key = ec.generate_private_key(ec.SECP256R1())
    name = x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, team),
                      x509.NameAttribute(NameOID.COMMON_NAME, f"{team} team CA")])  # fmt: skip
    usage = x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True, content_commitment=False,
                          key_encipherment=False, data_encipherment=False, key_agreement=False,
                          encipher_only=False, decipher_only=False)  # fmt: skip
    cert = (
        _builder(name, name, key.public_key(), days)
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(usage, critical=True)
        .sign(key, hashes.SHA256())
    )
    return Credential(f"{team} team CA", _pem(cert), _key_pem(key))


def issue(ca: Credential, name: str, hosts=(), days: int = VALID_DAYS) -> Credential:
    """A certificate for process ``name`` signed by ``ca``. ``hosts`` (IP addresses or DNS names
    the router is reached at) make it a server certificate too: TLS checks the address a client
    connects to against them, never against the CommonName."""
    ca_cert = x509.load_pem_x509_certificate(ca.cert_pem)
    ca_key = serialization.load_pem_private_key(ca.key_pem, password=None)
    key = ec.generate_private_key(ec.SECP256R1())
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)])
    # a member's certificate is for clients only, so it cannot serve a peer link beside the router
    uses = [ExtendedKeyUsageOID.CLIENT_AUTH] + ([ExtendedKeyUsageOID.SERVER_AUTH] if hosts else [])
    builder = (
        _builder(subject, ca_cert.subject, key.public_key(), days)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(x509.ExtendedKeyUsage(uses), critical=False)
    )
    if hosts:
        builder = builder.add_extension(x509.SubjectAlternativeName([_san(h) for h in hosts]), critical=False)
    return Credential(name, _pem(builder.sign(ca_key, hashes.SHA256())), _key_pem(key))


def router_config(ca: Credential, router: Credential, listen, keys: Keys, team_grants: dict[str, Grant]) -> dict:
    """The team router's Zenoh config: mutual TLS on ``listen`` and the ACL of ``team_grants``."""
    tls = {"root_ca_certificate_base64": _b64(ca.cert_pem), "listen_certificate_base64": _b64(router.cert_pem),
           "listen_private_key_base64": _b64(router.key_pem), "enable_mtls": True}  # fmt: skip
    return {**_base("router"), "listen": {"endpoints": list(listen)}, "transport": {"link": {"tls": tls}},
            "access_control": access_control(keys, team_grants)}  # fmt: skip


def member_config(ca: Credential, member: Credential, connect) -> dict:
    """A team process's Zenoh config: a client of the router at ``connect``, with its own certificate."""
    tls = {"root_ca_certificate_base64": _b64(ca.cert_pem), "connect_certificate_base64": _b64(member.cert_pem),
           "connect_private_key_base64": _b64(member.key_pem), "enable_mtls": True}  # fmt: skip
    return {**_base("client"), "connect": {"endpoints": list(connect)}, "listen": {"endpoints": []},
            "transport": {"link": {"tls": tls}}}  # fmt: skip


def access_control(keys: Keys, team_grants: dict[str, Grant]) -> dict:
    """Zenoh's ``access_control`` block: deny by default; every team credential may subscribe to
    the team's keys and receive them; each may put and declare tokens on its own grant only."""
    everyone = sorted(team_grants)
    rules = [
        {"id": "subscribe", "messages": ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"],
         "flows": ["ingress"], "permission": "allow", "key_exprs": [f"{keys.root}/**"]},
        {"id": "receive", "messages": MESSAGES_OUT, "flows": ["egress"], "permission": "allow",
         "key_exprs": [f"{keys.root}/**"]},
    ]  # fmt: skip
    subjects = [{"id": "team", "cert_common_names": everyone}]
    policies = [{"id": "team", "rules": ["subscribe", "receive"], "subjects": ["team"]}]
    for name, grant in sorted(team_grants.items()):
        own = []
        for kind, messages, key_exprs in (("put", ["put"], grant.puts), ("token", ["liveliness_token"], grant.tokens)):
            if key_exprs:
                own.append(f"{kind}:{name}")
                rules.append({"id": own[-1], "messages": messages, "flows": ["ingress"], "permission": "allow",
                              "key_exprs": list(key_exprs)})  # fmt: skip
        if own:
            subjects.append({"id": name, "cert_common_names": [name]})
            policies.append({"id": name, "rules": own, "subjects": [name]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}


@dataclass(frozen=True)
class Team:
    """A team's CA, its router's credential and every member's, with the router's endpoints."""

    ca: Credential
    router: Credential
    members: dict[str, Credential]
    grants: dict[str, Grant]

    def router_config(self, listen, keys: Keys) -> dict:
        return router_config(self.ca, self.router, listen, keys, self.grants)

    def member_config(self, name: str, connect) -> dict:
        return member_config(self.ca, self.members[name], connect)


def new_team(keys: Keys, agent_groups, hosts=("127.0.0.1", "localhost"), days: int = VALID_DAYS) -> Team:
    """A new CA and a credential for the router (valid at ``hosts``) and every member of ``grants``."""
    team_grants = grants(keys, agent_groups)
    ca = authority(keys.team, days)
    members = {name: issue(ca, name, days=days) for name in team_grants}
    return Team(ca, issue(ca, ROUTER, hosts, days), members, team_grants)


def write_team(out_dir: str, team: Team, keys: Keys, listen, connect) -> list[str]:
    """Write ``ca.pem``, ``ca.key`` and one config per process (``router.json5``, ``agent-3.json5``,
    ...) into ``out_dir``, readable by the owner only; returns the paths written."""
    os.makedirs(out_dir, mode=0o700, exist_ok=True)
    files = {"ca.pem": team.ca.cert_pem, "ca.key": team.ca.key_pem,
             f"{ROUTER}.json5": _json(team.router_config(listen, keys))}  # fmt: skip
    files.update({f"{name}.json5": _json(team.member_config(name, connect)) for name in sorted(team.members)})
    paths = []
    for name, data in files.items():
        path = os.path.join(out_dir, name)
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        paths.append(path)
    return paths


def _base(mode: str) -> dict:
    return {"mode": mode, "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}}}


def _builder(subject, issuer, public_key, days: int) -> x509.CertificateBuilder:
    now = datetime.datetime.now(datetime.UTC)
    return (
        x509.CertificateBuilder()
        .subject_name(subject)
        .issuer_name(issuer)
        .public_key(public_key)
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))  # a robot's clock a little behind
        .not_valid_after(now + datetime.timedelta(days=days))
    )


def _san(host: str):
    try:
        return x509.IPAddress(ipaddress.ip_address(host))
    except ValueError:
        return x509.DNSName(host)


def _pem(cert) -> bytes:
    return cert.public_bytes(serialization.Encoding.PEM)


def _key_pem(key) -> bytes:
    return key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())  # fmt: skip


def _b64(pem: bytes) -> str:
    return base64.b64encode(pem).decode("ascii")


def _json(config: dict) -> bytes:
    return (json.dumps(config, indent=2) + "\n").encode()

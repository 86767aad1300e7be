"""The robot profile's access control: who may publish what, from the topic registry.

Every process on a deployed robot joins the bus through the robot's router with an *identity*
(its TLS client certificate's common name and/or its user name). The registry says which role
publishes each topic (`TopicSpec.publisher`); `PUBLISHERS` says which identities play each role.
From these two the router's Zenoh access-control table is built, default deny, and a node checks
its own publishers against the same table before it declares them, so a refused publication is
explained at once instead of being dropped by the router without a word.

Every identity may subscribe to everything of its robot; it may announce the liveliness tokens
of its own nodes only (`NODES`: the agent decides whether a base is alive from the drivers' and
the twin's tokens, so a viewer must not be able to pose as one); only the agent (and an operator,
for the emergency stop) may publish commands, and only the operator may release the emergency
stop; drivers and the twin publish their sensors; a viewer (the recorder, `ease echo`, a
workstation) only listens.
"""

from __future__ import annotations

import enum
from typing import Any

from firmware_bridge.bus import topics
from firmware_bridge.bus.profiles import ProfileError
from firmware_bridge.bus.topics import Role, Topic


class Identity(enum.StrEnum):
    AGENT = "agent"
    DRIVERS = "drivers"
    TWIN = "twin"
    OPERATOR = "operator"
    VIEWER = "viewer"


#: Which identities play each publishing role of the registry.
PUBLISHERS: dict[Role, frozenset[Identity]] = {
    Role.CAMERA: frozenset({Identity.DRIVERS, Identity.TWIN}),
    Role.BASE: frozenset({Identity.DRIVERS, Identity.TWIN}),
    Role.ARM: frozenset({Identity.DRIVERS, Identity.TWIN}),
    Role.AGENT: frozenset({Identity.AGENT}),
    Role.SAFETY: frozenset({Identity.AGENT, Identity.OPERATOR}),
    # The agent and the drivers may engage the emergency stop; only a person may release it.
    Role.OPERATOR: frozenset({Identity.OPERATOR}),
    Role.TWIN: frozenset({Identity.TWIN}),
}


#: The node names each identity runs (their liveliness tokens, `<robot>/node/<name>`).
NODES: dict[Identity, tuple[str, ...]] = {
    Identity.AGENT: ("agent",),
    Identity.DRIVERS: ("base_driver", "arm_driver", "camera_driver", "emulated_robot"),
    Identity.TWIN: ("twin",),
    Identity.OPERATOR: ("operator",),
    Identity.VIEWER: ("recorder", "replay", "viewer"),
}


class AccessDenied(ProfileError):
    """A publication the robot's access control would refuse; the message says who may."""

    def __init__(self, identity: str, topic: Topic) -> None:
        allowed = sorted(allowed_publishers(topic))
        super().__init__(
            f"identity {identity!r} may not publish {topic.value} on the robot profile: the robot's "
            f"access control allows it only for {', '.join(allowed)}; run this node with one of "
            "those identities' certificates and passwords (see docs/deployment.md)")
        self.identity, self.topic = identity, topic


def parse_identity(name: str) -> Identity:
    try:
        return Identity(name)
    except ValueError:
        raise ValueError(f"unknown identity {name!r}; choose one of "
                         f"{', '.join(i.value for i in Identity)}") from None


def allowed_publishers(topic: Topic) -> frozenset[Identity]:
    return PUBLISHERS[topics.spec(topic).publisher]


def may_publish(identity: Identity | str, topic: Topic) -> bool:
    try:
        return Identity(identity) in allowed_publishers(topic)
    except ValueError:  # not an identity at all
        return False


def check_publish(identity: Identity | str, topic: Topic) -> None:
    """Raise AccessDenied unless `identity` may publish `topic`."""
    if not may_publish(identity, topic):
        raise AccessDenied(str(identity), topic)


def published_by(identity: Identity) -> tuple[Topic, ...]:
    return tuple(spec.topic for spec in topics.all_specs() if identity in PUBLISHERS[spec.publisher])


def access_control(robot: str, *, by_username: bool, by_certificate: bool) -> dict[str, Any]:
    """The router's `access_control` table for `robot`: default deny; each identity a subject
    matched by its user name and/or its certificate's common name (both must match when both are
    in use); everyone may listen to the robot's keys and keep a liveliness token; publishing as
    the registry and PUBLISHERS say."""
    if not (by_username or by_certificate):
        raise ValueError("access control needs identities: user names, client certificates or both")
    robot = topics.validate_robot_name(robot)
    everything = [f"{robot}/**"]
    rules: list[dict[str, Any]] = [
        {"id": "listen", "permission": "allow", "flows": ["ingress", "egress"],
         "messages": ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"],
         "key_exprs": everything},
        # Everyone hears every token; the router announces them onwards (egress) ...
        {"id": "hear-tokens", "permission": "allow", "flows": ["egress"], "messages": ["liveliness_token"],
         "key_exprs": [topics.nodes_selector(robot)]},
        {"id": "receive", "permission": "allow", "flows": ["egress"], "messages": ["put", "delete"],
         "key_exprs": everything},
    ]
    subjects, policies = [], []
    for identity in Identity:
        subject: dict[str, Any] = {"id": identity.value}
        if by_username:
            subject["usernames"] = [identity.value]
        if by_certificate:
            subject["cert_common_names"] = [identity.value]
        subjects.append(subject)
        granted = ["listen", "receive", "hear-tokens", f"announce-{identity.value}"]
        # ... but each identity may declare only its own nodes' tokens (ingress).
        rules.append({"id": f"announce-{identity.value}", "permission": "allow", "flows": ["ingress"],
                      "messages": ["liveliness_token"],
                      "key_exprs": [topics.node_token_key(robot, name) for name in NODES[identity]]})
        if keys := [topics.spec(t).key(robot) for t in published_by(identity)]:
            rules.append({"id": f"publish-{identity.value}", "permission": "allow", "flows": ["ingress"],
                          "messages": ["put", "delete"], "key_exprs": keys})
            granted.append(f"publish-{identity.value}")
        policies.append({"rules": granted, "subjects": [identity.value]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}

"""The shared-secret HMAC: what is signed survives the wire, anything changed or replayed
does not, and a bad secret configuration is one clear error."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from es_interfaces.msg import EvaluatorStatus, Generation
from es_interfaces.srv import RequestWork
from es_optimizer.ros.signing import SecretError, Signer, load_secret

KEY = b"k" * 32


def over_the_wire(msg):
    return deserialize_message(serialize_message(msg), type(msg))


def test_a_signed_message_checks_after_the_wire_and_any_change_breaks_it():
    signer = Signer(KEY)
    for _ in range(20):  # CDR padding is not deterministic: the encoding must not depend on it
        status = signer.sign(EvaluatorStatus(evaluator_id="/e", families=["mujoco"]))
        assert signer.check(over_the_wire(status)) == ""
    generation = Generation(run_id="r", generation=3)
    generation.centre = np.linspace(0, 1, 1000)
    received = over_the_wire(signer.sign(generation))
    assert signer.check(received) == ""
    received.centre[10] += 1e-12
    assert "does not match" in signer.check(received)
    assert "does not match" in Signer(b"o" * 32).check(over_the_wire(generation))
    assert "not signed" in signer.check(Generation(run_id="r"))


def test_a_response_is_bound_to_its_request_nonce():
    signer = Signer(KEY)
    offer = signer.sign(RequestWork.Response(run_id="r", lease_id=9), nonce=41)
    assert signer.check(over_the_wire(offer), nonce=41) == ""
    assert "does not match" in signer.check(over_the_wire(offer), nonce=42)


def test_without_a_secret_nothing_is_signed_and_everything_passes():
    signer = Signer(None)
    assert not signer.enabled and not signer.sign(Generation()).signature
    assert signer.check(Generation()) == ""


def test_secret_configuration_errors_name_the_problem(tmp_path):
    assert load_secret({}) is None
    assert load_secret({"ES_ROS2_SECRET": "x" * 16}) == b"x" * 16
    key = tmp_path / "es.key"
    key.write_text("y" * 40 + "\n")
    assert load_secret({"ES_ROS2_SECRET_FILE": str(key)}) == b"y" * 40
    with pytest.raises(SecretError, match="at least 16"):
        load_secret({"ES_ROS2_SECRET": "short"})
    with pytest.raises(SecretError, match="not both"):
        load_secret({"ES_ROS2_SECRET": "x" * 16, "ES_ROS2_SECRET_FILE": str(key)})
    with pytest.raises(SecretError, match="No such file"):
        load_secret({"ES_ROS2_SECRET_FILE": str(tmp_path / "missing")})

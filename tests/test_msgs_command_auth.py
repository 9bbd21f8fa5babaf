"""obm_msgs_py.command_auth: the tag is HMAC-SHA256(key, stamp ‖ torques) truncated to 128 bits, as
the module documents it, computed here independently (hashlib's HMAC object over the packed
payload); it verifies only for its own key, stamp and torques."""
import hashlib
import hmac
import struct

import pytest

from obm_msgs_py.command_auth import TAG_PREFIX, CommandSigner, new_key


def _independent_tag(key_hex, t_ns, effort):
    payload = struct.pack("<qI", t_ns, len(effort)) + b"".join(struct.pack("<d", e) for e in effort)
    return TAG_PREFIX + hmac.new(bytes.fromhex(key_hex), payload, hashlib.sha256).hexdigest()[:32]


@pytest.mark.parametrize("effort", [(0.125, -0.5), (1e-300, -0.0), (0.1, 0.2, 0.3)])
def test_the_tag_is_the_documented_hmac(effort):
    key = new_key()
    s = CommandSigner(key)
    t_ns = 1_234_567_890_123
    tag = s.tag(t_ns, effort)
    assert tag == _independent_tag(key, t_ns, effort)
    assert s.verify(tag, t_ns, effort)
    assert not s.verify(tag, t_ns + 1, effort)                       # another sample
    assert not s.verify(tag, t_ns, (effort[0] + 1e-12,) + tuple(effort[1:]))   # another torque
    assert not CommandSigner(new_key()).verify(tag, t_ns, effort)    # another key
    flipped = tag[:-1] + ("0" if tag[-1] != "0" else "1")
    assert not s.verify(flipped, t_ns, effort)
    assert not s.verify(tag[len(TAG_PREFIX):], t_ns, effort)        # no prefix
    assert not s.verify(None, t_ns, effort)


def test_a_bad_key_is_refused():
    with pytest.raises(ValueError, match="hexadecimal"):
        CommandSigner("not hex")
    with pytest.raises(ValueError, match="128 bits"):
        CommandSigner("ab" * 15)          # 120 bits

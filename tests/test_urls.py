"""Connection URLs (tigris_companion/urls.py): one parser, one port-0 rule for the link, the
service's feed and the SITL."""

from __future__ import annotations

import pytest

from tigris_companion.autopilot.errors import LinkError
from tigris_companion.autopilot.link import parse_url as link_parse_url
from tigris_companion.urls import Endpoint, UrlError, parse_feed_url, parse_url


def test_forms():
    assert parse_url("udpin:0.0.0.0:14550") == Endpoint("udpin", host="0.0.0.0", port=14550)
    assert parse_url("serial:/dev/ttyAMA0:921600") == Endpoint("serial", device="/dev/ttyAMA0", baud=921600)
    assert str(parse_url("tcp:[::1]:5760")) == "tcp:[::1]:5760"
    assert parse_feed_url("udp:127.0.0.1:14600", listen=True) == ("127.0.0.1", 14600)


@pytest.mark.parametrize("url, listen", [("udpin:127.0.0.1:0", None), ("tcpin:127.0.0.1:0", None),
                                         ("udp:127.0.0.1:0", True)])
def test_port_0_where_this_end_listens(url, listen):
    assert parse_url(url, ("udpin", "tcpin", "udp"), listen=listen).port == 0


@pytest.mark.parametrize("url, listen", [("udpout:127.0.0.1:0", None), ("tcp:127.0.0.1:0", None),
                                         ("udp:127.0.0.1:0", False)])
def test_no_port_0_where_this_end_sends_or_connects(url, listen):
    with pytest.raises(UrlError, match=r"port 1\.\.65535"):
        parse_url(url, ("udpout", "tcp", "udp"), listen=listen)


@pytest.mark.parametrize("bad", ["udpin:h:65536", "udpin:h:000014550", "udpin:h:1\u00b2", "udpin:h:\u0661\u0662",
                                 "udpin:h:-1", "udpin::14550", "udpin:14550", "serial:/dev/x:0", "serial:/dev/x",
                                 "udp:1.2.3.4:5", "nonsense"])
def test_malformed_urls_are_url_errors_naming_the_url(bad):
    with pytest.raises(UrlError) as err:
        parse_url(bad)
    assert repr(bad) in str(err.value)


def test_feed_url_names_its_form_and_the_link_raises_link_error():
    with pytest.raises(UrlError, match="expected udp:HOST:PORT"):
        parse_feed_url("tcp:127.0.0.1:14600", listen=True)
    with pytest.raises(LinkError, match="port 1..65535"):
        link_parse_url("udpout:127.0.0.1:0")

// The one HOST:PORT parser: every spelling a user types, the listen-only port 0, and the error
// that names what was wrong; host_port_text is its inverse.
#include "inbetween/protocol/host_port.h"

#include <gtest/gtest.h>

namespace inbetween::protocol {
namespace {

TEST(HostPort, ReadsAddressesNamesAndBracketedIpv6) {
  struct Case {
    const char* text;
    const char* host;
    std::uint16_t port;
  };
  for (const Case& c : {Case{"127.0.0.1:7450", "127.0.0.1", 7450},
                        Case{"localhost:1", "localhost", 1},
                        Case{"pose-server.studio.internal:65535", "pose-server.studio.internal", 65535},
                        Case{"[::1]:80", "::1", 80},
                        Case{"[fe80::1%eth0]:7450", "fe80::1%eth0", 7450}}) {
    SCOPED_TRACE(c.text);
    Result<HostPort> parsed = parse_host_port(c.text);
    ASSERT_TRUE(parsed.ok()) << parsed.error().message;
    EXPECT_EQ(parsed->host, c.host);
    EXPECT_EQ(parsed->port, c.port);
    EXPECT_EQ(host_port_text(parsed->host, parsed->port), c.text);
  }
}

TEST(HostPort, PortZeroOnlyWhereListeningAllowsIt) {
  EXPECT_FALSE(parse_host_port("127.0.0.1:0").ok());
  Result<HostPort> any = parse_host_port("127.0.0.1:0", PortZero::kAllow);
  ASSERT_TRUE(any.ok());
  EXPECT_EQ(any->port, 0);
}

TEST(HostPort, RefusesWhatIsNotHostColonPortAndSaysWhat) {
  struct Case {
    const char* text;
    const char* says;
  };
  for (const Case& c : {Case{"localhost", "expected HOST:PORT"}, Case{":7450", "expected HOST:PORT"},
                        Case{"127.0.0.1:", "expected HOST:PORT"},
                        Case{"::1:7450", "an IPv6 address needs brackets"},
                        Case{"[::1:7450", "in brackets"}, Case{"[]:7450", "in brackets"},
                        Case{"host:http", "port must be a number from 1 to 65535, got 'http'"},
                        Case{"host:70000", "got '70000'"}, Case{"host:-1", "got '-1'"},
                        Case{"host:74 50", "got '74 50'"}}) {
    SCOPED_TRACE(c.text);
    Result<HostPort> parsed = parse_host_port(c.text);
    ASSERT_FALSE(parsed.ok()) << parsed->host << " " << parsed->port;
    EXPECT_NE(parsed.error().message.find(c.says), std::string::npos) << parsed.error().message;
  }
}

}  // namespace
}  // namespace inbetween::protocol

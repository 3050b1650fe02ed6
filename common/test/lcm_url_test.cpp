#include "qm/common/lcm_url.hpp"

#include <gtest/gtest.h>

namespace qm {
namespace {

TEST(LcmUrl, ReceiveBufferIsAddedOnlyToUdpmUrlsThatDoNotSetOne) {
  EXPECT_EQ(with_receive_buffer("udpm://239.255.76.67:7700?ttl=0", 2048),
            "udpm://239.255.76.67:7700?ttl=0&recv_buf_size=2048");
  EXPECT_EQ(with_receive_buffer("udpm://239.255.76.67:7700", 2048), "udpm://239.255.76.67:7700?recv_buf_size=2048");
  EXPECT_EQ(with_receive_buffer("udpm://h:1?recv_buf_size=9", 2048), "udpm://h:1?recv_buf_size=9");
  EXPECT_EQ(with_receive_buffer("memq://", 2048), "memq://");
  EXPECT_EQ(with_receive_buffer("udpm://h:1", 0), "udpm://h:1");
}

}  // namespace
}  // namespace qm

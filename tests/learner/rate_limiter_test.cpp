#include <gtest/gtest.h>
TEST(Placeholder1, BeingWritten) { SUCCEED(); }

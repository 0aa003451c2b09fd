#include <gtest/gtest.h>
TEST(Placeholder2, BeingWritten) { SUCCEED(); }

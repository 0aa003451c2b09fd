#include <gtest/gtest.h>
TEST(Placeholder3, BeingWritten) { SUCCEED(); }

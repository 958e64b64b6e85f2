// A snippet that is a program's body: its includes at the top, the rest inside main().
// @includes

int main() {
  // @snippet
  return 0;
}

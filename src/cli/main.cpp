// Placeholder until the CLI lands (replaced in this same change).
#include <cstdio>
int main() { std::puts("fvr"); return 0; }

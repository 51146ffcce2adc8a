// Placeholder so the library exists before the ortho issue lands.
namespace evortho::ortho_internal {
int Placeholder() { return 0; }
}

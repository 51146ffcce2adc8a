// Placeholder so the library exists before the SfM issue lands.
namespace evortho::sfm_internal {
int Placeholder() { return 0; }
}

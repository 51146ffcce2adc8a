// Placeholder so the library exists before the events issue lands.
namespace evortho::events_internal {
int Placeholder() { return 0; }
}  // namespace evortho::events_internal

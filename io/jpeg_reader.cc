#include "io/jpeg_reader.h"

#include <csetjmp>
#include <cstdio>

#include <jerror.h>
#include <jpeglib.h>

namespace evortho {
namespace {

// libjpeg reports fatal errors through error_exit (which must not return:
// longjmp back to DecodeJpeg) and warnings through emit_message(-1).
struct ErrorManager {
  jpeg_error_mgr pub;
  std::jmp_buf jump;
  JpegDecodeResult* result;
};

void OnError(j_common_ptr cinfo) {
  auto* m = reinterpret_cast<ErrorManager*>(cinfo->err);
  char buf[JMSG_LENGTH_MAX];
  (*cinfo->err->format_message)(cinfo, buf);
  m->result->error = buf;
  std::longjmp(m->jump, 1);
}

void OnMessage(j_common_ptr cinfo, int level) {
  if (level >= 0) return;  // trace messages
  auto* m = reinterpret_cast<ErrorManager*>(cinfo->err);
  ++cinfo->err->num_warnings;
  if (cinfo->err->msg_code == JWRN_JPEG_EOF) m->result->truncated = true;
  char buf[JMSG_LENGTH_MAX];
  (*cinfo->err->format_message)(cinfo, buf);
  auto& w = m->result->warnings;
  // libjpeg repeats a warning per corrupt segment: keep a few distinct ones.
  if (w.size() < 8 && (w.empty() || w.back() != buf)) w.emplace_back(buf);
}

}  // namespace

bool LooksLikeJpeg(const std::string& bytes) {
  return bytes.size() >= 3 && static_cast<unsigned char>(bytes[0]) == 0xFF &&
         static_cast<unsigned char>(bytes[1]) == 0xD8 &&
         static_cast<unsigned char>(bytes[2]) == 0xFF;
}

JpegDecodeResult DecodeJpeg(const std::string& bytes) {
  JpegDecodeResult result;
  jpeg_decompress_struct cinfo;
  ErrorManager err;
  cinfo.err = jpeg_std_error(&err.pub);
  err.pub.error_exit = OnError;
  err.pub.emit_message = OnMessage;
  err.result = &result;
  // No locals with destructors between setjmp and the last libjpeg call:
  // longjmp skips them. The output Mat lives in `result`, declared before.
  if (setjmp(err.jump)) {
    jpeg_destroy_decompress(&cinfo);
    result.image.release();
    return result;
  }
  jpeg_create_decompress(&cinfo);
  jpeg_mem_src(&cinfo, reinterpret_cast<const unsigned char*>(bytes.data()),
               static_cast<unsigned long>(bytes.size()));
  jpeg_read_header(&cinfo, TRUE);
  if (cinfo.num_components == 1) {
    cinfo.out_color_space = JCS_GRAYSCALE;
  } else if (cinfo.num_components == 3) {
    cinfo.out_color_space = JCS_EXT_BGR;
  } else {
    result.unsupported = true;
    jpeg_destroy_decompress(&cinfo);
    return result;
  }
  jpeg_start_decompress(&cinfo);
  result.image.create(static_cast<int>(cinfo.output_height), static_cast<int>(cinfo.output_width),
                      cinfo.output_components == 1 ? CV_8UC1 : CV_8UC3);
  while (cinfo.output_scanline < cinfo.output_height) {
    JSAMPROW row = result.image.ptr<unsigned char>(static_cast<int>(cinfo.output_scanline));
    jpeg_read_scanlines(&cinfo, &row, 1);
  }
  jpeg_finish_decompress(&cinfo);
  jpeg_destroy_decompress(&cinfo);
  return result;
}

}  // namespace evortho

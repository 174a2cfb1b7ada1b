# cmake/deb/shlib-depends.cmake: the Depends of the nearfar package when dpkg-shlibdeps cannot
# compute them, i.e. for cross builds (NEARFAR_DEB_SHLIBDEPS OFF). A cross build links against a
# sysroot that scripts/setup-deps --arch unpacks with mmdebstrap --variant=extract, which leaves
# no dpkg database behind, so dpkg-shlibdeps finds neither the target's libraries' packages nor
# their symbols files. This table maps each shared library (DT_NEEDED soname) to its Debian 12
# package with the version dpkg-shlibdeps computed for the amd64 build: within bookworm every
# architecture carries the same library versions, so the bound holds for arm64 and armhf too.
# cmake/deb/depends-from-table.cmake applies it to the packaged binaries and fails on a soname
# missing here (add it, with the version a native `scripts/package` prints on its Depends line).
#
# Each entry: "SONAME=DEPENDENCY".
set(NEARFAR_SHLIB_DEPENDS
  "libc.so.6=libc6 (>= 2.35)"
  "libm.so.6=libc6 (>= 2.35)"
  "libpthread.so.0=libc6 (>= 2.35)"
  "libdl.so.2=libc6 (>= 2.35)"
  "librt.so.1=libc6 (>= 2.35)"
  "ld-linux-aarch64.so.1=libc6 (>= 2.35)"
  "ld-linux-armhf.so.3=libc6 (>= 2.35)"
  "ld-linux-x86-64.so.2=libc6 (>= 2.35)"
  "libstdc++.so.6=libstdc++6 (>= 11)"
  "libgcc_s.so.1=libgcc-s1 (>= 3.0)"
  "libcrypt.so.1=libcrypt1 (>= 1:4.3.0)"
  "libsocketcan.so.2=libsocketcan2 (>= 0.0.12)"
  "libv4l2.so.0=libv4l-0 (>= 0.5.0)"
  "libv4lconvert.so.0=libv4lconvert0 (>= 0.5.0)"
  "libopencv_core.so.406=libopencv-core406 (>= 4.6.0+dfsg)"
  "libopencv_imgproc.so.406=libopencv-imgproc406 (>= 4.6.0+dfsg)"
  "libopencv_calib3d.so.406=libopencv-calib3d406 (>= 4.6.0+dfsg)"
  "libopencv_imgcodecs.so.406=libopencv-imgcodecs406 (>= 4.6.0+dfsg)"
  "libopencv_dnn.so.406=libopencv-dnn406 (>= 4.6.0+dfsg)"
  "libopencv_features2d.so.406=libopencv-features2d406 (>= 4.6.0+dfsg)"
  "libopencv_flann.so.406=libopencv-flann406 (>= 4.6.0+dfsg)")

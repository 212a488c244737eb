cmake_minimum_required(VERSION 3.25)
project(endoscale_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(endoscale REQUIRED)
add_executable(consumer main.cc)
# Every target: a public header of each is included by main.cc.
target_link_libraries(consumer PRIVATE endoscale::run endoscale::eval endoscale::train
                      endoscale::datasets endoscale::metrics endoscale::synth)

<?xml version="1.0"?>
<!-- An RGBA film: no environment, so alpha is the coverage of the shapes (a sphere, a
     cylinder and a disk against nothing), filtered by a mitchell filter whose negative
     lobes ring around the silhouettes, as in Mitsuba. -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <integrator type="path"><integer name="max_depth" value="4"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world"><lookat origin="0, 1, 6" target="0, 0.5, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="96"/>
            <integer name="height" value="72"/>
            <string name="pixel_format" value="rgba"/>
            <rfilter type="mitchell"/>
        </film>
    </sensor>
    <shape type="sphere">
        <point name="center" x="-0.9" y="0.6" z="0"/>
        <float name="radius" value="0.6"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.4, 0.3"/></bsdf>
    </shape>
    <shape type="cylinder">
        <point name="p0" x="0.8" y="0" z="0.2"/>
        <point name="p1" x="1.0" y="1.3" z="0"/>
        <float name="radius" value="0.3"/>
        <bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.3, 0.6, 0.4"/></bsdf></bsdf>
    </shape>
    <shape type="disk">
        <transform name="to_world"><scale value="0.5"/><rotate x="1" angle="-60"/><translate x="0" y="-0.2" z="1"/></transform>
        <bsdf type="diffuse"/>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale value="0.8"/><rotate x="1" angle="90"/><translate y="3" z="1"/></transform>
        <emitter type="area"><rgb name="radiance" value="10"/></emitter>
    </shape>
</scene>
